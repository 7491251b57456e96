//! Surrogate-screened Monte Carlo: the plain sampler's order statistics for a fraction of its
//! simulations (ptc.md "the sampling scheme is yours … a surrogate checked against full runs").
//!
//! The samples are the plain sampler's draws, and every reported quantile and interval end is
//! one of them, simulated. What changes is which draws are simulated:
//!
//! 1. A design of draws spread over the factors' space (greedy maximin) is simulated, and a
//!    surrogate of ln(stopping distance) in the factors' logarithms (a polyharmonic spline
//!    through every simulated draw) is fitted to it. Its largest error on further draws it had
//!    not seen, per unit of distance from the nearest simulated draw, sets each draw's margin ε
//!    (ln distance; far from any simulated draw, wider); the surrogate is refitted each round.
//!    The first draws checked are those the design's surrogate puts nearest the reported values.
//! 2. Every draw is ranked by its simulated value where it has one and by the surrogate where it
//!    has not. The values a quantile reports sit at three ranks (its own and its interval's
//!    ends); within ε of each such value is where a wrong surrogate could change the answer, so
//!    every draw whose surrogate value falls there is simulated, and each such run checks the
//!    surrogate that chose it (ε is [`MARGIN_PER_ERROR`], three, times the largest error per
//!    unit of distance any check found, times the draw's distance to the nearest simulated
//!    draw).
//! 3. Repeat until no unsimulated draw lies within ε of a reported value. Then each reported
//!    value is a simulated draw's, and every unsimulated draw lies, within ε, on the side of it
//!    that its surrogate says, so the count of draws below it is the true count: the quantiles
//!    and intervals are those of the plain sampler with the same seed.
//!
//! What it costs: the mean, sd and histogram use the surrogate's value for the unsimulated
//! draws (the report says how many were simulated and the surrogate's largest observed error),
//! and the equality with the plain sampler rests on the surrogate's error staying below ε where
//! it was not checked. A draw that does not stop, or a band that would take the simulated share
//! past [`MAX_SCREENED_SHARE`], sends the rest of the draws to full simulation.

use super::uncertainty::{perturb, Factors, Uncertainty};
use super::verdict::RunVerdict;
use crate::engine::predict::{predict, Budget, EngineError};
use crate::engine::scenario::Scenario;
use nalgebra::{DMatrix, DVector};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use utoipa::ToSchema;

/// The margin ε is this many times the largest surrogate error observed (-).
pub const MARGIN_PER_ERROR: f64 = 3.0;
/// The smallest margin (ln distance, -): 0.02 %, above the integrator's noise at rtol ≤ 1e-5.
pub const MARGIN_FLOOR: f64 = 2e-4;
/// Share of the draws past which screening stops and simulates every draw (-). (At 0.5, four
/// confidence levels on the 4-car MRAC stops gave up in 5 of 16 replayed samplings, each after
/// about 500 draws, to simulate all 1,000; `tests/screening_replay.rs`.)
pub const MAX_SCREENED_SHARE: f64 = 0.8;
/// Draws simulated to check the surrogate before it screens (besides its design): those the
/// design's surrogate puts nearest the reported values.
pub const CHECK_SAMPLES: usize = 16;
/// Design draws per varying factor, at least [`DESIGN_MIN`], where several quantiles are
/// reported: they spread over the distribution, and a surrogate good across it pays.
pub const DESIGN_PER_FACTOR: usize = 10;
/// Design draws per varying factor where one quantile is reported: its interval sits in one
/// tail, where the checks and the band refine the surrogate. (10 took a sixth more runs at P95
/// on the replayed draws, and came nearer to misjudging one; `tests/screening_replay.rs`.)
pub const DESIGN_PER_FACTOR_ONE_QUANTILE: usize = 6;
/// Fewest design draws.
pub const DESIGN_MIN: usize = 12;
/// Simulated draws past which the surrogate is no longer refitted (its dense solve grows as the
/// cube of this).
pub const MAX_CENTRES: usize = 400;
/// Draws below which screening cannot pay for its design; every draw is simulated.
pub const MIN_SCREENED_SAMPLES: usize = 100;

/// The screening's knobs, the constants above by default; other values are for replaying
/// recorded distances ([`screen`]) to measure what a setting costs and risks.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ScreeningParams {
    /// [`MARGIN_PER_ERROR`].
    pub margin_per_error: f64,
    /// [`CHECK_SAMPLES`].
    pub check_samples: usize,
    /// [`DESIGN_PER_FACTOR`].
    pub design_per_factor: usize,
    /// [`DESIGN_PER_FACTOR_ONE_QUANTILE`].
    pub design_per_factor_one_quantile: usize,
    /// [`DESIGN_MIN`].
    pub design_min: usize,
    /// [`MAX_SCREENED_SHARE`].
    pub max_screened_share: f64,
}

impl Default for ScreeningParams {
    fn default() -> Self {
        Self {
            margin_per_error: MARGIN_PER_ERROR,
            check_samples: CHECK_SAMPLES,
            design_per_factor: DESIGN_PER_FACTOR,
            design_per_factor_one_quantile: DESIGN_PER_FACTOR_ONE_QUANTILE,
            design_min: DESIGN_MIN,
            max_screened_share: MAX_SCREENED_SHARE,
        }
    }
}

/// Simulates the draws at the given indices: each one's stopping distance (m; `None`: did not
/// stop), in the order asked.
pub type Simulate<'a> = dyn Fn(&[usize]) -> Result<Vec<Option<f64>>, EngineError> + 'a;

/// How the draws become stopping distances.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash, Serialize, Deserialize, ToSchema)]
#[serde(rename_all = "snake_case")]
pub enum Scheme {
    /// Every draw simulated.
    Plain,
    /// Draws simulated where a surrogate cannot decide the quantiles (the default).
    #[default]
    Screened,
}

/// What the sampler did.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, ToSchema)]
pub struct SamplingReport {
    /// The scheme asked for.
    pub scheme: Scheme,
    /// Draws simulated (the nominal run is one more). With `plain`, all of them.
    pub simulated: usize,
    /// Largest |ln(simulated / surrogate)| over the simulated draws the surrogate was not fitted
    /// to (-); null with `plain`, or when screening gave up.
    pub surrogate_max_error_relative: Option<f64>,
    /// The widest margin ε given to a draw left to the surrogate (-):
    /// [`MARGIN_PER_ERROR`] (three) times the largest error per unit of distance to the
    /// nearest simulated draw that any check found, times that draw's distance; null with
    /// `plain`.
    pub margin_relative: Option<f64>,
    /// The vehicle model the draws ran at (`Scenario::distance_fidelity`): `rigid` for a long
    /// train, whose draws need only their distances; otherwise the nominal run's.
    pub fidelity: String,
    /// The factor on every draw's distance (-): the nominal run's distance at its fidelity over
    /// the same run at the draws' (1 where they are the same), so that the draws carry the
    /// nominal model's distance and the sampling only its spread.
    pub calibration: f64,
}

/// Each draw's stopping distance (m; `None`: did not stop) in draw order, and the report.
#[derive(Clone, Debug)]
pub struct Sampled {
    /// Stopping distance of each draw: simulated, or the surrogate's where screening left it.
    pub distances_m: Vec<Option<f64>>,
    /// What the sampler did.
    pub report: SamplingReport,
    /// What each simulated draw's run did (slides, stops), by draw; `None` where the draw was
    /// left to the surrogate. Empty when the distances came from elsewhere (a replay).
    pub verdicts: Vec<Option<RunVerdict>>,
}

impl Sampled {
    /// Distances that were all simulated, under `scheme`.
    pub fn simulated_all(distances_m: Vec<Option<f64>>, scheme: Scheme) -> Self {
        let n = distances_m.len();
        Self {
            distances_m,
            report: SamplingReport {
                scheme,
                simulated: n,
                surrogate_max_error_relative: None,
                margin_relative: None,
                fidelity: String::new(),
                calibration: 1.0,
            },
            verdicts: Vec::new(),
        }
    }

    /// The verdict of the simulated draw whose distance is `distance_m` (a reported quantile
    /// is always a simulated draw's); `None` when no simulated draw has it.
    pub fn verdict_at(&self, distance_m: f64) -> Option<&RunVerdict> {
        self.distances_m
            .iter()
            .zip(&self.verdicts)
            .find(|(d, v)| **d == Some(distance_m) && v.is_some())
            .and_then(|(_, v)| v.as_ref())
    }

    /// Simulated draws in which a wheel slid, and the vehicles that slid in any of them.
    pub fn lockups(&self) -> (usize, Vec<usize>) {
        let slid: Vec<&RunVerdict> = self.verdicts.iter().flatten().filter(|v| v.wheel_lockup).collect();
        let mut vehicles: Vec<usize> = slid.iter().flat_map(|v| v.lockup_vehicles.iter().copied()).collect();
        vehicles.sort_unstable();
        vehicles.dedup();
        (slid.len(), vehicles)
    }
}

type Run = (Option<f64>, RunVerdict);

fn run_all(s: &Scenario, draws: &[Factors], idx: &[usize], budget: &Budget) -> Result<Vec<Run>, EngineError> {
    idx.par_iter()
        .map(|&i| predict(&perturb(s, &draws[i]), budget).map(|p| (p.stopping_distance_m, RunVerdict::of(&p))))
        .collect()
}

/// The draws of `u` turned into stopping distances by `u`'s scheme, with the quantiles at
/// `ps` decided by simulated draws, and each simulated draw's verdict. `nominal_m` is the
/// nominal run's distance at the fidelity of `s`: where the draws run at another
/// ([`Scenario::distance_fidelity`]), one more run of the nominal there gives the factor that
/// carries their distances to the nominal's model (`SamplingReport::calibration`).
pub fn sample(
    s: &Scenario,
    u: &Uncertainty,
    ps: &[f64],
    nominal_m: Option<f64>,
    budget: &Budget,
) -> Result<Sampled, EngineError> {
    let at = s.for_distance();
    let fidelity = at.fidelity();
    let calibration = match nominal_m {
        Some(d) if fidelity != s.fidelity() => {
            predict(&at, budget)?.stopping_distance_m.filter(|&r| r > 0.0).map_or(1.0, |r| d / r)
        }
        _ => 1.0,
    };
    let draws = u.draws(s);
    let verdicts = std::sync::Mutex::new(vec![None; draws.len()]);
    let simulate = |idx: &[usize]| -> Result<Vec<Option<f64>>, EngineError> {
        let runs = run_all(&at, &draws, idx, budget)?;
        let distances = runs.iter().map(|r| r.0.map(|d| d * calibration)).collect();
        // Only this sampler's own calls hold the lock, one at a time, after their runs.
        let mut v = verdicts.lock().unwrap_or_else(std::sync::PoisonError::into_inner);
        for (&i, r) in idx.iter().zip(runs) {
            v[i] = Some(r.1);
        }
        Ok(distances)
    };
    let sampled = screen(u, &draws, ps, &ScreeningParams::default(), &simulate)?;
    let report = SamplingReport { fidelity: fidelity.name().to_string(), calibration, ..sampled.report };
    Ok(Sampled {
        verdicts: verdicts.into_inner().unwrap_or_else(std::sync::PoisonError::into_inner),
        report,
        ..sampled
    })
}

/// [`sample`] with the simulation of a draw given: `simulate` answers for `draws` by index.
/// The engine passes the train's simulation; a replay passes distances recorded once, to
/// measure the screening's settings against the plain sampler without simulating again.
pub fn screen(
    u: &Uncertainty,
    draws: &[Factors],
    ps: &[f64],
    params: &ScreeningParams,
    simulate: &Simulate,
) -> Result<Sampled, EngineError> {
    let n = draws.len();
    let active = Active::of(u);
    if u.scheme == Scheme::Plain || u.return_samples || n < MIN_SCREENED_SAMPLES {
        let all: Vec<usize> = (0..n).collect();
        return Ok(Sampled::simulated_all(simulate(&all)?, u.scheme));
    }
    if active.dims() == 0 {
        // Every draw is the nominal scenario, bit for bit: one run answers them all.
        let d = simulate(&[0])?[0];
        return Ok(Sampled {
            verdicts: Vec::new(),
            distances_m: vec![d; n],
            report: SamplingReport {
                scheme: u.scheme,
                simulated: 1,
                surrogate_max_error_relative: Some(0.0),
                margin_relative: Some(0.0),
                fidelity: String::new(),
                calibration: 1.0,
            },
        });
    }
    let mut sc = Screening::new(u, draws, &active, ps, simulate);
    let per_factor = if ps.len() == 1 { params.design_per_factor_one_quantile } else { params.design_per_factor };
    let design = maximin(&sc.x, (per_factor * active.dims()).max(params.design_min).min(n));
    for (&i, d) in design.iter().zip(simulate(&design)?) {
        sc.known[i] = Some(d);
    }
    if design.iter().any(|&i| sc.known[i] == Some(None)) {
        return sc.give_up();
    }
    let Some((mut surrogate, mut est)) = sc.fit(None) else { return sc.give_up() };
    let mut next = sc.first_checks(&est, params.check_samples);
    // The surrogate's error grows with the distance to the nearest simulated draw (it
    // interpolates those), so the margin does: ε_i = MARGIN_PER_ERROR·k·h_i, with k the largest
    // error per distance any check found.
    let mut h = sc.spacing();
    let (mut max_err, mut per_distance, mut widest) = (0.0_f64, 0.0_f64, 0.0_f64);
    while !next.is_empty() {
        if (sc.simulated() + next.len()) as f64 > params.max_screened_share * n as f64 {
            return sc.give_up();
        }
        // Each run checks the surrogate that chose it, which had not seen it. The error bound
        // is the largest any check found (a refitted surrogate is held to its predecessors':
        // the latest round alone can be a few lucky draws).
        for (&i, d) in next.iter().zip(simulate(&next)?) {
            let Some(d) = d else { return sc.give_up() };
            sc.known[i] = Some(Some(d));
            let e = (d.ln() - est[i]).abs();
            max_err = max_err.max(e);
            per_distance = per_distance.max(e / h[i].max(f64::MIN_POSITIVE));
        }
        let Some(refit) = sc.fit(Some(surrogate)) else { return sc.give_up() };
        (surrogate, est) = refit;
        h = sc.spacing();
        let margin = |i: usize| (params.margin_per_error * per_distance * h[i]).max(MARGIN_FLOOR);
        let reported = sc.reported(&est);
        next = (0..n)
            .filter(|&i| sc.known[i].is_none() && reported.iter().any(|&v| (est[i] - v).abs() <= margin(i)))
            .collect();
        widest = (0..n).filter(|&i| sc.known[i].is_none()).map(margin).fold(0.0, f64::max);
    }
    Ok(Sampled {
        verdicts: Vec::new(),
        distances_m: sc.known.iter().zip(&est).map(|(k, &e)| k.unwrap_or(Some(e.exp()))).collect(),
        report: SamplingReport {
            scheme: u.scheme,
            simulated: sc.simulated(),
            surrogate_max_error_relative: Some(max_err),
            margin_relative: Some(widest),
            fidelity: String::new(),
            calibration: 1.0,
        },
    })
}

/// One screening's draws and what is known of them.
struct Screening<'a> {
    scheme: Scheme,
    /// Each draw's features ([`Active::features`]).
    x: Vec<Vec<f64>>,
    /// The 1-based ranks the reported values sit at, over all levels, sorted.
    ranks: Vec<usize>,
    /// Each draw's simulated distance once simulated (`Some(None)`: it did not stop).
    known: Vec<Option<Option<f64>>>,
    simulate: &'a Simulate<'a>,
}

impl<'a> Screening<'a> {
    fn new(u: &Uncertainty, draws: &[Factors], active: &Active, ps: &[f64], simulate: &'a Simulate<'a>) -> Self {
        let n = draws.len();
        let mut ranks: Vec<usize> = ps.iter().flat_map(|&p| decisive_ranks(n, p)).collect();
        ranks.sort_unstable();
        ranks.dedup();
        Self {
            scheme: u.scheme,
            x: draws.iter().map(|f| active.features(f)).collect(),
            ranks,
            known: vec![None; n],
            simulate,
        }
    }

    fn simulated(&self) -> usize {
        self.known.iter().filter(|k| k.is_some()).count()
    }

    /// Simulates every draw not simulated yet: the plain sampler's answer.
    fn give_up(mut self) -> Result<Sampled, EngineError> {
        let rest: Vec<usize> = (0..self.known.len()).filter(|&i| self.known[i].is_none()).collect();
        for (&i, d) in rest.iter().zip((self.simulate)(&rest)?) {
            self.known[i] = Some(d);
        }
        Ok(Sampled::simulated_all(self.known.iter().map(|k| k.flatten()).collect(), self.scheme))
    }

    /// The surrogate of every simulated draw so far (all stopped: a draw that did not stop
    /// gives up screening), or `keep` past [`MAX_CENTRES`], and its ln distance at every draw.
    fn fit(&self, keep: Option<Surrogate>) -> Option<(Surrogate, Vec<f64>)> {
        let (x, known) = (&self.x, &self.known);
        let idx: Vec<usize> = (0..known.len()).filter(|&i| known[i].is_some()).collect();
        let sur = match keep {
            Some(k) if idx.len() > MAX_CENTRES => k,
            keep => {
                let xs: Vec<&[f64]> = idx.iter().map(|&i| x[i].as_slice()).collect();
                let ys: Vec<f64> = idx.iter().map(|&i| known[i].flatten().map_or(f64::NAN, f64::ln)).collect();
                // Draws checked near a reported value can sit so close together in one
                // factor that the interpolation system is singular to working precision; the
                // surrogate before them stands (its error is what the checks measured).
                match (Surrogate::fit(&xs, &ys), keep) {
                    (Some(s), _) | (None, Some(s)) => s,
                    (None, None) => return None,
                }
            }
        };
        let est = x.iter().map(|xi| sur.eval(xi)).collect();
        Some((sur, est))
    }

    /// The ln distances at the reported ranks, ranking each draw by its simulated value where
    /// it has one and by the surrogate's `est` where not.
    fn reported(&self, est: &[f64]) -> Vec<f64> {
        let known = &self.known;
        let mut order: Vec<f64> = (0..known.len()).map(|i| known[i].flatten().map_or(est[i], f64::ln)).collect();
        order.sort_by(f64::total_cmp);
        self.ranks.iter().map(|&r| order[r - 1]).collect()
    }

    /// The first check: `count` draws the fit has not seen, those it puts nearest the reported
    /// values, where its error decides the answer and where they would be simulated anyway. (A
    /// random subset, the first draws by index, the setting before 2026-12-15, measured the
    /// error where it matters less and cost a sixth more runs in `tests/screening_replay.rs`.)
    fn first_checks(&self, est: &[f64], count: usize) -> Vec<usize> {
        let reported = self.reported(est);
        let gap = |i: usize| reported.iter().map(|v| (est[i] - v).abs()).fold(f64::INFINITY, f64::min);
        let mut open: Vec<usize> = (0..self.known.len()).filter(|&i| self.known[i].is_none()).collect();
        open.sort_by(|&a, &b| gap(a).total_cmp(&gap(b)));
        open.truncate(count);
        open
    }

    /// Each draw's distance to the nearest simulated draw, in features.
    fn spacing(&self) -> Vec<f64> {
        let known = &self.known;
        let centres: Vec<&[f64]> =
            (0..known.len()).filter(|&i| known[i].is_some()).map(|i| self.x[i].as_slice()).collect();
        self.x.iter().map(|xi| centres.iter().map(|c| dist2(xi, c)).fold(f64::INFINITY, f64::min).sqrt()).collect()
    }
}

/// The 1-based ranks whose values the p-quantile of n draws reports: its own, and its 95 %
/// interval's ends where they exist.
fn decisive_ranks(n: usize, p: f64) -> Vec<usize> {
    let (l, u) = super::distribution::ci95_ranks(n, p);
    let k = ((n as f64 * p).ceil() as usize).clamp(1, n);
    [l, k, u].into_iter().filter(|r| (1..=n).contains(r)).collect()
}

/// The factors that vary, and their scales.
struct Active {
    /// (which train-wide factor, its relative sd).
    factors: Vec<(usize, f64)>,
    /// The relative sd of a car's brake (its shoe force and its friction together), where it
    /// varies.
    car_brake: Option<f64>,
    /// The relative sd of a wagon's mass, where it varies.
    car_mass: Option<f64>,
}

impl Active {
    fn of(u: &Uncertainty) -> Self {
        let s = &u.spreads;
        let sds = [
            s.adhesion_relative_sd,
            s.mass_relative_sd,
            s.brake_force_relative_sd,
            s.propagation_relative_sd,
            s.cylinder_time_relative_sd,
        ];
        let brake = s.car_brake_force_relative_sd.hypot(s.car_shoe_friction_relative_sd);
        Self {
            factors: sds.iter().copied().enumerate().filter(|&(_, sd)| sd > 0.0).collect(),
            car_brake: (brake > 0.0).then_some(brake),
            car_mass: (s.car_mass_relative_sd > 0.0).then_some(s.car_mass_relative_sd),
        }
    }
    fn dims(&self) -> usize {
        self.factors.len() + usize::from(self.car_brake.is_some()) + usize::from(self.car_mass.is_some())
    }
    /// ln(factor)/sd of each varying train-wide factor: about the standard normal draw, O(1)
    /// for the fit. The per-car factors enter as what they come to for the whole train
    /// ([`Factors::train_of_cars`]), scaled the same way by their sd over √n: what the train's
    /// aggregate leaves out (which cars, where in the train) is the surrogate's error, measured
    /// by its checks like any other.
    fn features(&self, f: &Factors) -> Vec<f64> {
        let all = [f.adhesion, f.mass, f.brake_force, f.propagation, f.cylinder_time];
        let mut x: Vec<f64> = self.factors.iter().map(|&(j, sd)| all[j].ln() / sd).collect();
        let root_n = (f.cars.len().max(1) as f64).sqrt();
        if let Some(sd) = self.car_brake {
            x.push(f.train_of_cars.brake_force.ln() * root_n / sd);
        }
        if let Some(sd) = self.car_mass {
            x.push(f.train_of_cars.mass.ln() * root_n / sd);
        }
        x
    }
}

/// Greedy maximin: the draw nearest the centre, then repeatedly the draw farthest from those
/// chosen, `m` in all; the design reaches the corners the tail quantiles live in.
fn maximin(x: &[Vec<f64>], m: usize) -> Vec<usize> {
    let origin = vec![0.0; x.first().map_or(0, Vec::len)];
    let first = (0..x.len()).min_by(|&i, &j| dist2(&x[i], &origin).total_cmp(&dist2(&x[j], &origin)));
    let Some(first) = first else { return Vec::new() };
    let mut chosen = vec![first];
    let mut nearest: Vec<f64> = x.iter().map(|xi| dist2(xi, &x[first])).collect();
    while chosen.len() < m {
        let Some(far) = (0..x.len()).max_by(|&i, &j| nearest[i].total_cmp(&nearest[j])) else { break };
        if nearest[far] <= 0.0 {
            break;
        }
        chosen.push(far);
        for (k, xi) in x.iter().enumerate() {
            nearest[k] = nearest[k].min(dist2(xi, &x[far]));
        }
    }
    chosen
}

/// A polyharmonic spline: φ(r) = r³ on the simulated draws plus a linear polynomial,
/// interpolating every simulated draw; it follows the kinks where one brake limit hands over to
/// another better than a global polynomial does, and sharpens as draws are added near the
/// reported values.
struct Surrogate {
    centres: Vec<Vec<f64>>,
    weights: Vec<f64>,
    /// Constant, then one slope per feature.
    linear: Vec<f64>,
}

fn dist2(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(p, q)| (p - q).powi(2)).sum()
}

fn r3(a: &[f64], b: &[f64]) -> f64 {
    dist2(a, b).powf(1.5)
}

impl Surrogate {
    fn eval(&self, x: &[f64]) -> f64 {
        let radial: f64 = self.centres.iter().zip(&self.weights).map(|(c, w)| w * r3(x, c)).sum();
        radial + self.linear[0] + x.iter().zip(&self.linear[1..]).map(|(a, b)| a * b).sum::<f64>()
    }

    /// The interpolant of `y` at `x`; `None` when the system is singular (fewer draws in general
    /// position than the linear part needs) or a value is not finite.
    fn fit(x: &[&[f64]], y: &[f64]) -> Option<Self> {
        let d = x.first()?.len();
        let (m, q) = (x.len(), d + 1);
        if m < q || y.iter().any(|v| !v.is_finite()) {
            return None;
        }
        // [Φ P; Pᵀ 0] [w; c] = [y; 0]: Φ the cubic kernel between the draws, P = [1 x].
        let t = m + q;
        let a = DMatrix::from_fn(t, t, |i, j| match (i < m, j < m) {
            (true, true) => r3(x[i], x[j]),
            (true, false) if j == m => 1.0,
            (true, false) => x[i][j - m - 1],
            (false, true) if i == m => 1.0,
            (false, true) => x[j][i - m - 1],
            (false, false) => 0.0,
        });
        let r = DVector::from_fn(t, |i, _| if i < m { y[i] } else { 0.0 });
        let c = solve(a, r)?;
        Some(Self {
            centres: x.iter().map(|v| v.to_vec()).collect(),
            weights: c.rows(0, m).iter().copied().collect(),
            linear: c.rows(m, q).iter().copied().collect(),
        })
    }
}

/// Solves A c = r by Gaussian elimination with partial pivoting; `None` if A is singular to
/// working precision. Not nalgebra's `lu()`: that scales the pivot column by the pivot's
/// reciprocal, where this divides by the pivot, and the last bits of the surrogate (so of a
/// screened distribution's mean and sd) would move; the row operations are nalgebra's, the
/// same arithmetic as written out (row − pivot·f).
fn solve(mut a: DMatrix<f64>, mut r: DVector<f64>) -> Option<DVector<f64>> {
    let t = r.len();
    let scale = a.amax();
    for c in 0..t {
        let p = (c..t).max_by(|&i, &j| a[(i, c)].abs().total_cmp(&a[(j, c)].abs()))?;
        if a[(p, c)].abs() <= 1e-12 * scale {
            return None;
        }
        a.swap_rows(c, p);
        r.swap_rows(c, p);
        let pivot = a.view((c, c), (1, t - c)).clone_owned();
        for i in c + 1..t {
            let f = a[(i, c)] / a[(c, c)];
            let mut row = a.view_mut((i, c), (1, t - c));
            row -= &pivot * f;
            r[i] -= f * r[c];
        }
    }
    let mut c = DVector::zeros(t);
    for i in (0..t).rev() {
        let s: f64 = (i + 1..t).map(|k| a[(i, k)] * c[k]).sum();
        c[i] = (r[i] - s) / a[(i, i)];
    }
    Some(c)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::engine::ptc::distribution::summarize;
    use crate::engine::ptc::uncertainty::Spreads;

    /// A stopping distance that hands over from the brakes' limit to adhesion's over about
    /// 40 m, as a function of the draw's factors: screening through a simulation that is this
    /// function must report the plain sampler's quantiles and intervals, for a fraction of the
    /// calls.
    fn kinked_m(f: &Factors) -> f64 {
        let braking = 900.0 * f.mass / f.brake_force;
        let adhesion = 850.0 * f.mass / f.adhesion;
        let smooth_max = 0.5 * (braking + adhesion + ((braking - adhesion).powi(2) + 40.0_f64.powi(2)).sqrt());
        smooth_max * (1.0 + 0.02 * (f.mass - 1.0).powi(2))
    }

    #[test]
    fn screening_a_known_function_reports_the_plain_quantiles_for_few_calls() {
        // Measured 191 and 733 calls (the settings before 2026-12-15: 183, and 1,000 after giving
        // up at half); 800 and more would mean it gave up screening.
        for (confidence, at_most) in [(vec![0.95], 300), (vec![0.5, 0.9, 0.95, 0.99], 799)] {
            let spreads = Spreads {
                adhesion_relative_sd: 0.15,
                mass_relative_sd: 0.03,
                brake_force_relative_sd: 0.1,
                ..Spreads::EXACT
            };
            let u = Uncertainty { spreads, samples: 1000, seed: 3, confidence, ..Default::default() };
            let draws: Vec<Factors> = (0..u.samples).map(|i| u.factors(i, 1)).collect();
            let calls = std::cell::Cell::new(0);
            let simulate = |idx: &[usize]| {
                calls.set(calls.get() + idx.len());
                Ok(idx.iter().map(|&i| Some(kinked_m(&draws[i]))).collect())
            };
            let screened = screen(&u, &draws, &u.confidence, &ScreeningParams::default(), &simulate).unwrap();
            let truth: Vec<Option<f64>> = draws.iter().map(|f| Some(kinked_m(f))).collect();
            let plain = summarize(None, &Sampled::simulated_all(truth, Scheme::Plain), &u);
            let got = summarize(None, &screened, &u);
            for (p, q) in plain.quantiles.iter().zip(&got.quantiles) {
                assert_eq!((p.stopping_distance_m, p.ci95_m), (q.stopping_distance_m, q.ci95_m), "p {}", p.p);
            }
            assert_eq!(screened.report.simulated, calls.get(), "every call is reported");
            assert!(calls.get() <= at_most, "{} levels: {} calls", u.confidence.len(), calls.get());
        }
    }

    #[test]
    fn surrogate_interpolates_and_reproduces_a_linear_function() {
        let pts: Vec<Vec<f64>> =
            (0..30).map(|i| vec![(i as f64 * 0.37).sin() * 2.0, (i as f64 * 0.91).cos() * 2.5]).collect();
        let x: Vec<&[f64]> = pts.iter().map(Vec::as_slice).collect();
        let curved: Vec<f64> = pts.iter().map(|p| (p[0] - 0.3 * p[1]).abs() + p[1] * p[1]).collect();
        let s = Surrogate::fit(&x, &curved).expect("well posed");
        assert!(pts.iter().zip(&curved).all(|(p, y)| (s.eval(p) - y).abs() < 1e-8));
        // The linear tail is reproduced exactly away from the centres too.
        let linear: Vec<f64> = pts.iter().map(|p| 1.0 + 2.0 * p[0] - 0.5 * p[1]).collect();
        let s = Surrogate::fit(&x, &linear).expect("well posed");
        assert!((s.eval(&[0.4, -1.1]) - (1.0 + 0.8 + 0.55)).abs() < 1e-8);
    }

    #[test]
    fn too_few_points_for_the_linear_part_is_no_fit() {
        let pts = [[0.0, 1.0], [1.0, 0.0]];
        let x: Vec<&[f64]> = pts.iter().map(|p| p.as_slice()).collect();
        assert!(Surrogate::fit(&x, &[1.0, 2.0]).is_none());
    }

    #[test]
    fn maximin_takes_the_centre_then_the_extremes() {
        let x: Vec<Vec<f64>> = [-3.0, -1.0, 0.1, 0.5, 2.0, 2.9].iter().map(|&v| vec![v]).collect();
        assert_eq!(maximin(&x, 3), vec![2, 0, 5]);
    }

    #[test]
    fn decisive_ranks_are_the_quantile_and_its_interval() {
        assert_eq!(decisive_ranks(100, 0.5), vec![40, 50, 61]);
        // p = 0.99 of 100: no upper order statistic qualifies.
        assert_eq!(decisive_ranks(100, 0.99).len(), 2);
    }
}
