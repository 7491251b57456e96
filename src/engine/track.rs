//! Track profile: gradient and curvature against position (physics.md §4).

use super::table::{eval_rows, Interpolation};

/// A curved stretch of track.
#[derive(Clone, Debug, PartialEq)]
pub struct Curve {
    /// Start position (m from the train's front at brake request).
    pub from_m: f64,
    /// End position (m).
    pub to_m: f64,
    /// Radius (m).
    pub radius_m: f64,
}

/// Gradient (piecewise linear, positive uphill in the direction of travel) and curves.
#[derive(Clone, Debug, PartialEq, Default)]
pub struct Track {
    /// Rows (position m, gradient ‰), positions strictly increasing; empty means level.
    pub gradient_permille: Vec<(f64, f64)>,
    /// Curved stretches.
    pub curves: Vec<Curve>,
}

/// Curve resistance, eq 2.22: 6116/R newtons per tonne (R in m).
pub const CURVE_RESISTANCE_N_PER_TONNE_M: f64 = 6116.0;

/// What the grade force on any mass takes from a gradient gp (‰): sin and cos of its angle
/// atan(gp/1000), and 1 + (gp/1000)².
#[derive(Clone, Copy, Debug)]
struct Incline {
    sin: f64,
    cos: f64,
    one_plus_slope2: f64,
}

impl Incline {
    fn of(gp: f64) -> Self {
        let slope = gp / 1000.0;
        let angle = slope.atan();
        Incline { sin: angle.sin(), cos: angle.cos(), one_plus_slope2: 1.0 + slope * slope }
    }
}

/// The last incline of [`Track::force_at_cached`], for the next body of a run of them, and
/// the gradient where it is one value over the run's whole span ([`GradeCache::over`]).
#[derive(Clone, Copy, Debug, Default)]
pub struct GradeCache {
    /// The last gradient and slope looked up and its [`Incline`].
    last: Option<((f64, f64), Incline)>,
    /// (from, to, gradient and slope): what [`Track::gradient_at`] answers everywhere in
    /// [from, to] (m).
    uniform: Option<(f64, f64, (f64, f64))>,
}

impl GradeCache {
    /// Whether [`GradeCache::over`] found the gradient one value under every body of the span,
    /// with no curves.
    pub fn is_uniform(&self) -> bool {
        self.uniform.is_some()
    }

    /// A cache for bodies between track positions `from_m` and `to_m`: where no gradient row
    /// lies between them and the gradient does not change along the row interval they share,
    /// [`Track::gradient_at`] gives every one of them the same answer (a constant piece's
    /// slope is +0, so its linear term is +0 at every position of the piece), and the
    /// cache gives it without a look-up each.
    pub fn over(track: &Track, from_m: f64, to_m: f64) -> Self {
        let rows = &track.gradient_permille;
        let (i, j) = (rows.partition_point(|p| p.0 <= from_m), rows.partition_point(|p| p.0 <= to_m));
        let constant = i == 0 || i == rows.len() || rows[i - 1].1 == rows[i].1;
        let uniform =
            (i == j && constant && track.curves.is_empty()).then(|| (from_m, to_m, track.gradient_at(from_m)));
        Self { last: None, uniform }
    }
}

impl Track {
    /// [`Track::force_at`], the incline of the body before taken again where this one stands
    /// on the same gradient and slope and there are no curves (its mass then scales the same
    /// sine and cosine): a long train's wagons on a grade, whose arctangent, sine and cosine
    /// each were a third of a rigid stop on a descent. The cache is keyed by the gradient
    /// alone: keyed by the mass too, it missed at every wagon of a sample whose cars each
    /// carry a mass of their own (the per-car factors).
    pub fn force_at_cached(&self, x: f64, mass_kg: f64, g: f64, cache: &mut GradeCache) -> (f64, f64) {
        if !self.curves.is_empty() {
            return self.force_at(x, mass_kg, g);
        }
        let (gp, dgp) = match cache.uniform {
            Some((from, to, gradient)) if from <= x && x <= to => gradient,
            _ => self.gradient_at(x),
        };
        let incline = match cache.last {
            Some((k, incline)) if k == (gp, dgp) => incline,
            _ => {
                let incline = Incline::of(gp);
                cache.last = Some(((gp, dgp), incline));
                incline
            }
        };
        self.force_on(x, mass_kg, g, (gp, dgp), incline)
    }

    /// Gradient at a position (‰) and its slope (‰/m).
    pub fn gradient_at(&self, x: f64) -> (f64, f64) {
        eval_rows(&self.gradient_permille, Interpolation::Linear, x)
    }

    /// Resisting force along the track from grade and curvature on a body of `mass_kg` at `x`
    /// (N, positive opposing forward motion on an up-grade), and its derivative in x (N/m).
    pub fn force_at(&self, x: f64, mass_kg: f64, g: f64) -> (f64, f64) {
        let (gp, dgp) = self.gradient_at(x);
        self.force_on(x, mass_kg, g, (gp, dgp), Incline::of(gp))
    }

    /// [`Track::force_at`] where the gradient and slope there are `gradient` and their incline
    /// `incline`.
    fn force_on(&self, x: f64, mass_kg: f64, g: f64, gradient: (f64, f64), incline: Incline) -> (f64, f64) {
        let dgp = gradient.1;
        let Incline { sin, cos, one_plus_slope2 } = incline;
        let grade = mass_kg * g * sin;
        let d_grade = mass_kg * g * cos / one_plus_slope2 * dgp / 1000.0;
        let curve: f64 = self
            .curves
            .iter()
            .filter(|c| x >= c.from_m && x < c.to_m)
            .map(|c| CURVE_RESISTANCE_N_PER_TONNE_M / c.radius_m * mass_kg / 1000.0)
            .sum();
        (grade + curve, d_grade)
    }

    /// Steepest falling gradient anywhere on the profile (‰, ≤ 0).
    pub fn steepest_fall_permille(&self) -> f64 {
        self.gradient_permille.iter().map(|r| r.1).fold(0.0, f64::min)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn grade_and_curve() {
        let t = Track {
            gradient_permille: vec![(0.0, 0.0), (1000.0, 10.0)],
            curves: vec![Curve { from_m: 100.0, to_m: 200.0, radius_m: 611.6 }],
        };
        assert!((t.gradient_at(500.0).0 - 5.0).abs() < 1e-12);
        let (f, _) = t.force_at(150.0, 1000.0, 9.81);
        // 1 t on 1.5 ‰ plus 10 N/t of curve.
        assert!((f - (1000.0 * 9.81 * (0.0015f64).atan().sin() + 10.0)).abs() < 1e-9);
    }
}
