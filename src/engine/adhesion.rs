//! Adhesion coefficient μ at the wheel–rail contact (physics.md §3): an input, constant or a
//! table against time, distance or speed, or the Curtius–Kniffler curve.

pub use super::table::{Interpolation, Table};
use crate::engine::units::{mps_to_kmh, KMH_PER_MPS};

/// The adhesion model of one prediction.
#[derive(Clone, Debug, PartialEq)]
pub enum Adhesion {
    /// The same μ everywhere and always.
    Constant(f64),
    /// μ against time since braking was requested (s).
    ByTime(Table),
    /// μ against position along the track (m), felt by each wheelset under its own position.
    ByDistance(Table),
    /// μ against the wheelset's forward speed (km/h).
    BySpeed(Table),
    /// Curtius–Kniffler `μ(v) = 7.5/(v + 44) + 0.161` (v in km/h), times a rail-condition factor.
    CurtiusKniffler {
        /// Rail-condition factor (-): 1 for dry rail, lower for wet or contaminated rail.
        factor: f64,
    },
}

/// What μ depends on, evaluated for one wheelset.
#[derive(Clone, Copy, Debug, Default)]
pub struct AdhesionAt {
    /// μ (-).
    pub mu: f64,
    /// ∂μ/∂position (1/m).
    pub d_position: f64,
    /// ∂μ/∂speed (s/m).
    pub d_speed: f64,
}

impl Adhesion {
    /// Whether μ differs from one wheelset to another at the same time and speed.
    pub fn depends_on_position(&self) -> bool {
        matches!(self, Adhesion::ByDistance(_))
    }

    /// μ for a wheelset at track position `position_m` moving at `speed_mps`, at time `t_s`.
    pub fn at(&self, t_s: f64, position_m: f64, speed_mps: f64) -> AdhesionAt {
        self.at_with(t_s, position_m, speed_mps, |table, x| table.eval(x))
    }

    /// [`Self::at`] with the table read by `eval` (value and slope at an abscissa).
    fn at_with(
        &self,
        t_s: f64,
        position_m: f64,
        speed_mps: f64,
        eval: impl Fn(&Table, f64) -> (f64, f64),
    ) -> AdhesionAt {
        let none = |mu| AdhesionAt { mu, d_position: 0.0, d_speed: 0.0 };
        match self {
            Adhesion::Constant(mu) => none(*mu),
            Adhesion::ByTime(t) => none(eval(t, t_s).0),
            Adhesion::ByDistance(t) => {
                let (mu, s) = eval(t, position_m);
                AdhesionAt { mu, d_position: s, d_speed: 0.0 }
            }
            Adhesion::BySpeed(t) => {
                let (mu, s) = eval(t, mps_to_kmh(speed_mps));
                AdhesionAt { mu, d_position: 0.0, d_speed: s * KMH_PER_MPS }
            }
            Adhesion::CurtiusKniffler { factor } => {
                let v = mps_to_kmh(speed_mps).max(0.0);
                let mu = factor * (7.5 / (v + 44.0) + 0.161);
                let d = if speed_mps > 0.0 { -factor * 7.5 / (v + 44.0).powi(2) * KMH_PER_MPS } else { 0.0 };
                AdhesionAt { mu: mu.min(1.0), d_position: 0.0, d_speed: d }
            }
        }
    }

    /// Times at which μ jumps or kinks (for the integrator to land on).
    pub fn time_breakpoints(&self) -> Vec<f64> {
        match self {
            Adhesion::ByTime(t) => t.breakpoints().collect(),
            _ => Vec::new(),
        }
    }
}

/// An adhesion model whose table, if it has one, is indexed by a uniform grid over its
/// abscissae: a look-up bisects only the rows of its grid cell, not all of them. The models read μ under every axle in every evaluation (twice the
/// cells of a 60-row profile cost 120 words). It reads exactly what [`Adhesion::at`] reads.
#[derive(Clone, Debug)]
pub struct IndexedAdhesion {
    adhesion: Adhesion,
    index: RowIndex,
}

impl IndexedAdhesion {
    /// Indexes the table of `adhesion` (nothing to index for a constant or a formula).
    pub fn new(adhesion: &Adhesion) -> Self {
        let index = match adhesion {
            Adhesion::ByTime(t) | Adhesion::ByDistance(t) | Adhesion::BySpeed(t) => RowIndex::new(&t.rows),
            Adhesion::Constant(_) | Adhesion::CurtiusKniffler { .. } => RowIndex::new(&[]),
        };
        Self { adhesion: adhesion.clone(), index }
    }

    /// The model indexed.
    pub fn model(&self) -> &Adhesion {
        &self.adhesion
    }

    /// The same as [`Adhesion::at`] on the indexed model.
    #[inline]
    pub fn at(&self, t_s: f64, position_m: f64, speed_mps: f64) -> AdhesionAt {
        self.adhesion.at_with(t_s, position_m, speed_mps, |table, x| {
            super::table::read_rows_at(&table.rows, table.interpolation, self.index.partition_point(&table.rows, x), x)
        })
    }
}

/// Uniform cells over a table's abscissae, each holding the index of the first row above the
/// cell's lower edge (0 for the first cell, which also takes everything below and NaN).
#[derive(Clone, Debug)]
struct RowIndex {
    x0: f64,
    cells_per_unit: f64,
    start: Vec<u32>,
}

/// Grid cells per table row: with rows about evenly spaced a look-up steps at most once.
const CELLS_PER_ROW: usize = 2;

impl RowIndex {
    fn new(rows: &[(f64, f64)]) -> Self {
        if rows.len() < 2 {
            return Self { x0: 0.0, cells_per_unit: 0.0, start: vec![0] };
        }
        let (lo, hi) = (rows[0].0, rows[rows.len() - 1].0);
        let cells = CELLS_PER_ROW * rows.len();
        let cells_per_unit = cells as f64 / (hi - lo);
        let start = (0..cells)
            .map(|c| if c == 0 { 0 } else { rows.partition_point(|p| p.0 <= lo + c as f64 / cells_per_unit) as u32 })
            .collect();
        Self { x0: lo, cells_per_unit, start }
    }

    /// `rows.partition_point(|p| p.0 <= x)` for the rows this index was built on. The cell only
    /// picks where to start; the steps make the answer exact whatever rounding put x in it.
    #[inline]
    fn partition_point(&self, rows: &[(f64, f64)], x: f64) -> usize {
        // `as usize` saturates: below the first row and NaN give cell 0, far beyond the last
        // the last cell.
        let cell = (((x - self.x0) * self.cells_per_unit) as usize).min(self.start.len() - 1);
        // Bisect within the cell's rows (one or two when the rows are evenly spaced, many
        // where they bunch), then step over a cell edge that rounding put x on the wrong side of.
        let lo = self.start[cell] as usize;
        let hi = self.start.get(cell + 1).map_or(rows.len(), |&n| n as usize).max(lo);
        let mut i = lo + rows[lo..hi].partition_point(|p| p.0 <= x);
        while i < rows.len() && rows[i].0 <= x {
            i += 1;
        }
        while i > 0 && rows[i - 1].0 > x {
            i -= 1;
        }
        i
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::engine::units::kmh_to_mps;

    #[test]
    fn curtius_kniffler_at_rest_and_speed() {
        let a = Adhesion::CurtiusKniffler { factor: 1.0 };
        assert!((a.at(0.0, 0.0, 0.0).mu - (7.5 / 44.0 + 0.161)).abs() < 1e-12);
        assert!(a.at(0.0, 0.0, 25.0).mu < a.at(0.0, 0.0, 10.0).mu);
    }

    fn bits(a: AdhesionAt) -> [u64; 3] {
        [a.mu.to_bits(), a.d_position.to_bits(), a.d_speed.to_bits()]
    }

    #[test]
    fn indexed_reads_the_same_bits_as_the_table() {
        // Even and uneven spacing, one row, two rows, rows at negative abscissae.
        let row_sets: Vec<Vec<(f64, f64)>> = vec![
            (0..60).map(|i| (50.0 * i as f64, 0.05 + 0.001 * ((i * 37) % 100) as f64)).collect(),
            vec![(-200.0, 0.15), (-199.9, 0.2), (0.0, 0.3), (0.1, 0.12), (1e4, 0.25)],
            vec![(3.0, 0.2)],
            vec![(0.0, 0.3), (7.0, 0.12)],
            // 200 rows bunched into the first cell of 402: found by bisection inside it.
            (0..200).map(|i| (0.005 * i as f64, 0.1 + 0.0005 * i as f64)).chain([(1e5, 0.2)]).collect(),
        ];
        let mut seed = 11u64;
        let mut rnd = || {
            seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            (seed >> 11) as f64 / (1u64 << 53) as f64
        };
        for rows in row_sets {
            for interpolation in [Interpolation::Step, Interpolation::Linear] {
                let table = Table { rows: rows.clone(), interpolation };
                let (lo, hi) = (rows[0].0, rows[rows.len() - 1].0);
                // Every row, a hair either side of it, random points, beyond both ends, NaN and
                // the infinities.
                let mut xs: Vec<f64> = rows
                    .iter()
                    .flat_map(|r| [r.0, r.0.next_down(), r.0.next_up()])
                    .chain((0..2000).map(|_| lo - 100.0 + (hi - lo + 200.0) * rnd()))
                    .collect();
                xs.extend([f64::NAN, f64::INFINITY, f64::NEG_INFINITY, -1e300, 1e300]);
                for a in
                    [Adhesion::ByTime(table.clone()), Adhesion::ByDistance(table.clone()), Adhesion::BySpeed(table)]
                {
                    let ix = IndexedAdhesion::new(&a);
                    for &x in &xs {
                        // Position, time and speed (the speed table reads km/h).
                        for (t, p, v) in [(x, 1.0, 2.0), (1.0, x, 2.0), (1.0, 2.0, kmh_to_mps(x))] {
                            let (want, got) = (bits(a.at(t, p, v)), bits(ix.at(t, p, v)));
                            assert_eq!(want, got, "{a:?} at ({t}, {p}, {v})");
                        }
                    }
                }
            }
        }
        for a in [Adhesion::Constant(0.2), Adhesion::CurtiusKniffler { factor: 0.8 }] {
            let ix = IndexedAdhesion::new(&a);
            for v in [0.0, 5.0, 30.0] {
                assert_eq!(bits(a.at(1.0, 2.0, v)), bits(ix.at(1.0, 2.0, v)));
            }
        }
    }
}
