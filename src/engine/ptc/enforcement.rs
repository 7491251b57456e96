//! Braking to a target (ptc.md "Targets and braking curves"): where braking from the current
//! speed must start so that the train is at the target speed at the target, the enforcement
//! and warning points that follow from it, and the braking curve.
//!
//! On a track profile the braking distance depends on where braking starts, so every start is
//! solved on the profile: x + d(x) = target, with d the braking distance from x (nominal, or
//! at the confidence). The enforcement point lies one reaction run before the braking start;
//! the reaction run is [`reaction_run`], which counts the speed a descent adds before the
//! brakes act. The answer also says what the runs it rests on did ([`RunVerdict`]): a wheel
//! that slid makes a distance rest on a slide, and a train that did not stop has none.

use super::distribution::{quantile, sorted};
use super::screening::SamplingReport;
use super::uncertainty::{sample_distances, Uncertainty};
use super::verdict::RunVerdict;
use crate::engine::adhesion::Adhesion;
use crate::engine::predict::{predict, Budget, EngineError};
use crate::engine::prediction::NotStoppedReason;
use crate::engine::scenario::Scenario;
use crate::engine::text::rounded;
use crate::engine::track::Curve;
use crate::engine::units::mps_to_kmh;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use utoipa::ToSchema;

/// A braking start is solved until start + braking distance is within this of the target (m):
/// above the integrator's noise on the distance (about a millimetre at rtol 1e-6).
pub const START_TOLERANCE_M: f64 = 0.01;
/// A braking start at a confidence is solved to this (m): each evaluation is a sampled
/// quantile, and its own 95 % interval is metres wide.
pub const CONFIDENCE_TOLERANCE_M: f64 = 0.1;
/// A start whose braking overruns its target by no more than this is on target (m): the
/// rounding of the sums, not an overrun.
pub const ROUNDING_M: f64 = 1e-9;
/// Most braking-distance evaluations for one start (nominal runs).
pub const MAX_START_ITERATIONS: usize = 30;
/// Most sampled quantiles for the enforcement's start at a confidence.
pub const MAX_CONFIDENCE_ITERATIONS: usize = 6;
/// Time step of the reaction run's integration (s); its error on a constant grade is nil
/// (the motion is then exactly quadratic, which the midpoint rule integrates exactly).
pub const REACTION_STEP_S: f64 = 0.05;

/// What an enforcement question asks.
#[derive(Clone, Debug, PartialEq)]
pub struct Question {
    /// Target position ahead of the train's front now (m).
    pub target_distance_m: f64,
    /// Speed to be at or below there (m/s); 0: stop there.
    pub target_speed_mps: f64,
    /// Time from the enforcement decision to the brake request (s), run at the current speed
    /// or faster where the profile falls ([`reaction_run`]).
    pub reaction_time_s: f64,
    /// Warning given this long before enforcement, at the current speed (s).
    pub warning_time_s: f64,
    /// Confidence of the braking distance (-); it reads the scenario's uncertainty, and without
    /// one the nominal answer is taken (and the answer says so).
    pub confidence: f64,
    /// Speed step of the braking curve (m/s).
    pub curve_step_mps: f64,
}

/// The verdict.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Serialize, Deserialize, ToSchema)]
#[serde(rename_all = "snake_case")]
pub enum Status {
    /// Both distances positive, and the runs behind them stopped without a wheel sliding.
    Clear,
    /// The warning distance is ≤ 0, or a run behind the answer had a wheel slide (its distance
    /// rests on a slide): warn the crew.
    Warning,
    /// The enforcement distance is ≤ 0, or the train cannot meet the target: brake now.
    Enforce,
}

/// The run from the enforcement decision to the brake request.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize, ToSchema)]
pub struct ReactionRun {
    /// Distance run (m).
    pub distance_m: f64,
    /// Speed when the brake is requested (m/s in the engine; the answer reports km/h).
    pub end_speed_mps: f64,
}

/// The train's run over `time_s` from its front at `from_m` at `speed_mps`, before its brakes
/// act. The train holds its speed (the crew or the train control keeps it), and a falling
/// profile adds speed: the acceleration is the mass-weighted pull of the grade under every
/// vehicle, where it pulls forward, and nothing opposes it (no resistance, no curve drag, no
/// rotating inertia), so the run is never shorter nor slower than the train's own.
pub fn reaction_run(s: &Scenario, from_m: f64, speed_mps: f64, time_s: f64) -> ReactionRun {
    let centres = s.vehicle_centres_m();
    let masses: Vec<f64> = s.vehicles.iter().map(|v| v.total_mass_kg()).collect();
    let total: f64 = masses.iter().sum();
    let g = crate::engine::scenario::GRAVITY_MPS2;
    let pull = |front_m: f64| -> f64 {
        let f: f64 = centres
            .iter()
            .zip(&masses)
            .map(|(&c, &m)| {
                let slope = s.track.gradient_at(front_m + c).0 / 1000.0;
                -m * g * slope.atan().sin()
            })
            .sum();
        (f / total).max(0.0)
    };
    let steps = (time_s / REACTION_STEP_S).ceil().max(1.0) as usize;
    let h = time_s / steps as f64;
    let (mut x, mut v) = (from_m, speed_mps);
    for _ in 0..steps {
        // Midpoint rule: exact for a constant pull.
        let a1 = pull(x);
        let xm = x + 0.5 * h * v + 0.125 * h * h * a1;
        let a = pull(xm);
        x += h * v + 0.5 * h * h * a;
        v += h * a;
    }
    ReactionRun { distance_m: x - from_m, end_speed_mps: v }
}

/// `s` begun `start_m` further along the track at `speed_mps`: every position-referenced input
/// (gradient, curves, μ against distance) shifted back by `start_m`.
pub fn shifted(s: &Scenario, start_m: f64, speed_mps: f64) -> Scenario {
    let mut p = s.clone();
    p.initial_speed_mps = speed_mps;
    p.track.gradient_permille = s.track.gradient_permille.iter().map(|&(x, g)| (x - start_m, g)).collect();
    p.track.curves = s
        .track
        .curves
        .iter()
        .map(|c| Curve { from_m: c.from_m - start_m, to_m: c.to_m - start_m, radius_m: c.radius_m })
        .collect();
    if let Adhesion::ByDistance(t) = &mut p.adhesion {
        for r in &mut t.rows {
            r.0 -= start_m;
        }
    }
    p
}

/// One braking distance to the target speed from a start, with the runs behind it.
#[derive(Clone, Debug, PartialEq)]
pub struct Braking {
    /// Braking distance (m): the nominal run's, or the confidence quantile of the samples;
    /// `None` when it does not get down to the target speed.
    pub distance_m: Option<f64>,
    /// The nominal run's braking distance (m), `None` as above.
    pub nominal_m: Option<f64>,
    /// With samples, the quantile's 95 % interval (m).
    pub ci95_m: Option<[Option<f64>; 2]>,
    /// What the nominal run (and, with samples, the run of the draw at the quantile) did.
    pub verdict: RunVerdict,
    /// Simulations this braking distance took.
    pub simulations: usize,
    /// With samples, what the sampler did.
    pub sampling: Option<SamplingReport>,
}

/// The braking distance of `s` (already shifted to its start) to `target_speed_mps`: nominal,
/// or with `u` the `confidence` quantile of its samples; the verdict is the nominal run's and
/// the draw's at the quantile (a slide in that draw is a slide in the answer).
pub fn braking(
    s: &Scenario,
    target_speed_mps: f64,
    u: Option<&Uncertainty>,
    confidence: f64,
    budget: &Budget,
) -> Result<Braking, EngineError> {
    let mut to_target = s.clone();
    to_target.model.end_speed_mps = target_speed_mps;
    to_target.uncertainty = None;
    let nominal = predict(&to_target, budget)?;
    let verdict = RunVerdict::of(&nominal);
    let Some(u) = u else {
        return Ok(Braking {
            distance_m: nominal.stopping_distance_m,
            nominal_m: nominal.stopping_distance_m,
            ci95_m: None,
            verdict,
            simulations: 1,
            sampling: None,
        });
    };
    let u = Uncertainty { confidence: vec![confidence], ..u.clone() };
    let sampled = sample_distances(&to_target, &u, nominal.stopping_distance_m, budget)?;
    let q = quantile(&sorted(&sampled.distances_m), confidence);
    let simulations = 1 + sampled.report.simulated;
    let verdict = match q.stopping_distance_m.and_then(|d| sampled.verdict_at(d)) {
        Some(at_quantile) => verdict.and(at_quantile),
        // The quantile falls among draws that did not stop.
        None => RunVerdict { stopped: false, ..verdict },
    };
    Ok(Braking {
        distance_m: q.stopping_distance_m,
        nominal_m: nominal.stopping_distance_m,
        ci95_m: Some(q.ci95_m),
        verdict,
        simulations,
        sampling: Some(sampled.report),
    })
}

/// A solved braking start.
#[derive(Clone, Debug, PartialEq)]
pub struct Start {
    /// Where braking starts (m ahead of the front now); `None` when the train does not get down
    /// to the target speed from there.
    pub start_m: Option<f64>,
    /// The braking distance from there (m), at the scale asked.
    pub braking: Braking,
    /// Braking distances evaluated.
    pub iterations: usize,
    /// Whether start + distance met the target within the tolerance.
    pub converged: bool,
}

/// Where braking at `speed_of(x)` from `x` must start so that x + k·d(x) = `target_m`, d the
/// nominal braking distance from x, by secant iterations from `x0` (a fixed-point step while
/// the secant's slope is not trustworthy). `k` scales the nominal distance to a confidence
/// (1: nominal). The residual r = x + k·d(x) − target grows with x (a later start never stops
/// shorter), so the root is one. The start is taken only on the safe side: −tol < r ≤
/// [`ROUNDING_M`]; a start that would overrun by more is stepped back to aim half the
/// tolerance short.
fn solve_start(
    s: &Scenario,
    q: &Question,
    speed_of: &(dyn Fn(f64) -> f64 + Sync),
    k: f64,
    target_m: f64,
    x0: f64,
    budget: &Budget,
) -> Result<Start, EngineError> {
    let eval = |x: f64| braking(&shifted(s, x, speed_of(x)), q.target_speed_mps, None, q.confidence, budget);
    let mut x = x0;
    let mut prev: Option<(f64, f64)> = None;
    let mut simulations = 0;
    for i in 1..=MAX_START_ITERATIONS {
        let b = eval(x)?;
        simulations += b.simulations;
        let Some(d) = b.distance_m else {
            return Ok(Start { start_m: None, braking: b, iterations: i, converged: true });
        };
        let r = x + k * d - target_m;
        if r > -START_TOLERANCE_M && r <= ROUNDING_M {
            let braking = Braking { distance_m: Some(k * d), simulations, ..b };
            return Ok(Start { start_m: Some(x), braking, iterations: i, converged: true });
        }
        // The residual's slope is 1 + k·d'(x): near 1 on any grade the bounds allow.
        let slope = match prev {
            Some((xp, rp)) if (x - xp).abs() > 1e-9 => ((r - rp) / (x - xp)).clamp(0.2, 5.0),
            _ => 1.0,
        };
        prev = Some((x, r));
        // Aim at the root, and half the band short of it once a step would overrun.
        let aim = if r > 0.0 && r < START_TOLERANCE_M { -0.5 * START_TOLERANCE_M } else { 0.0 };
        x -= (r - aim) / slope;
    }
    // Not converged: the last start, moved back by its overrun (the residual grows with the
    // start, so that stops short of it).
    let b = eval(x)?;
    let start_m = b.distance_m.map(|d| x - (x + k * d - target_m).max(0.0));
    let braking = Braking { distance_m: b.distance_m.map(|d| k * d), simulations: simulations + b.simulations, ..b };
    Ok(Start { start_m, braking, iterations: MAX_START_ITERATIONS + 1, converged: false })
}

/// [`solve_start`] on the train's distance-fidelity model first, then from its start at the
/// train's own fidelity: the two agree within 0.1 % (tests/rigid.rs), so the second search
/// starts within a metre or so of its root and takes a run or two of the costly model instead
/// of its whole secant. Where the two are the same model, one search.
fn solve_start_coarse_then_fine(
    s: &Scenario,
    q: &Question,
    speed_of: &(dyn Fn(f64) -> f64 + Sync),
    k: f64,
    target_m: f64,
    x0: f64,
    budget: &Budget,
) -> Result<Start, EngineError> {
    let coarse_model = s.for_distance();
    if coarse_model.fidelity() == s.fidelity() {
        return solve_start(s, q, speed_of, k, target_m, x0, budget);
    }
    let coarse = solve_start(&coarse_model, q, speed_of, k, target_m, x0, budget)?;
    // Where the coarse model finds no start, the train's own model decides, from the same guess.
    let from = coarse.start_m.unwrap_or(x0);
    let mut fine = solve_start(s, q, speed_of, k, target_m, from, budget)?;
    fine.iterations += coarse.iterations;
    fine.braking.simulations += coarse.braking.simulations;
    Ok(fine)
}

/// One point of the braking curve.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, ToSchema)]
pub struct CurvePoint {
    /// Speed when braking starts (km/h).
    pub speed_kmh: f64,
    /// Braking distance from there to the target speed (m), braking from `braking_start_m`;
    /// null when the train does not get down to the target speed.
    pub braking_distance_m: Option<f64>,
    /// Where braking from this speed must start (m ahead of the train's front now) to be at the
    /// target speed at the target; null as above.
    pub braking_start_m: Option<f64>,
    /// Braking distances the start took to solve.
    pub iterations: usize,
    /// A wheel slid in this point's nominal run (its distance rests on a slide).
    pub wheel_lockup: bool,
}

/// The answer.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, ToSchema)]
pub struct Answer {
    /// Where braking must start (m ahead of the train's front now) to be at the target speed
    /// at the target, at the confidence: the braking curve's point at
    /// `braking_start_speed_kmh`; null when the train does not get down to the target speed.
    pub braking_start_m: Option<f64>,
    /// With uncertainty: the braking start that the ends of the quantile's 95 % interval give
    /// (m; the lower end from the longer distance); null without.
    pub braking_start_ci95_m: Option<[Option<f64>; 2]>,
    /// Speed when braking starts (km/h): the current speed, or more where the reaction run
    /// falls.
    pub braking_start_speed_kmh: f64,
    /// Braking distance from the braking start to the target speed, at the confidence (m);
    /// null as above.
    pub braking_distance_m: Option<f64>,
    /// The run from the enforcement point to the braking start (m), `reaction_time_s` at the
    /// current speed and more where the profile falls.
    pub reaction_distance_m: f64,
    /// How far the train may still run at its speed before the brake must be requested:
    /// braking start − reaction run (m); null as above.
    pub enforcement_distance_m: Option<f64>,
    /// enforcement distance − v·warning time (m); null as above.
    pub warning_distance_m: Option<f64>,
    /// The verdict.
    pub status: Status,
    /// Every run from the braking start reached the target speed.
    pub stopped: bool,
    /// Why a run did not.
    pub not_stopped_reason: Option<NotStoppedReason>,
    /// A wheel slid in a run the answer rests on (the nominal run from the braking start and,
    /// with uncertainty, the draw at the quantile): the distance rests on a slide.
    pub wheel_lockup: bool,
    /// Vehicles (0-based, front first) that slid in those runs.
    pub lockup_vehicles: Vec<usize>,
    /// What the braking distances rest on: `nominal` (no uncertainty) or `confidence`.
    pub basis: Basis,
    /// With uncertainty, the sampler's report of the last quantile at the braking start.
    pub sampling: Option<SamplingReport>,
    /// Braking curve from the target speed up to the current speed.
    pub curve: Vec<CurvePoint>,
    /// What the answer assumed, where it may surprise (the nominal answer taken without
    /// uncertainty, a start that did not converge, a target that cannot be met).
    pub notes: Vec<String>,
    /// Simulations run.
    pub simulations: usize,
}

impl Answer {
    /// The verdict in words, with what the runs behind it did.
    pub fn detail(&self) -> String {
        let m = |x: Option<f64>| x.map_or("none".to_string(), |x| format!("{:.1}", x));
        let mut d = match self.status {
            Status::Enforce if self.braking_start_m.is_none() => {
                "the train does not get down to the target speed: enforce".to_string()
            }
            Status::Enforce => format!("enforcement distance {} m: enforce", m(self.enforcement_distance_m)),
            Status::Warning => format!("warning distance {} m: warn", m(self.warning_distance_m)),
            Status::Clear => format!("warning distance {} m", m(self.warning_distance_m)),
        };
        let verdict = RunVerdict {
            stopped: self.stopped,
            not_stopped_reason: self.not_stopped_reason,
            wheel_lockup: self.wheel_lockup,
            lockup_vehicles: self.lockup_vehicles.clone(),
            runs: 1,
        };
        if let Some(c) = verdict.caveat() {
            d.push_str("; ");
            d.push_str(&c);
        }
        d
    }
}

/// What the braking distances rest on.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, ToSchema)]
#[serde(rename_all = "snake_case")]
pub enum Basis {
    /// The train has no uncertainty: the nominal run.
    Nominal,
    /// The quantile at the confidence of the train's uncertainty.
    Confidence,
}

/// The speeds of the curve: the target speed, then up in steps, ending at the current speed.
pub fn curve_speeds_mps(target_mps: f64, current_mps: f64, step_mps: f64) -> Vec<f64> {
    let mut v = vec![target_mps];
    let mut k = 1.0;
    while target_mps + k * step_mps < current_mps - 1e-9 {
        v.push(target_mps + k * step_mps);
        k += 1.0;
    }
    if current_mps > target_mps {
        v.push(current_mps);
    }
    v
}

/// A curve point's speed as reported (km/h): the grid speeds are whole steps in km/h, and the
/// round trip through m/s (15 km/h → 4.1666… m/s → 14.999999999999998) is rounded off.
fn curve_speed_kmh(speed_mps: f64) -> f64 {
    rounded(mps_to_kmh(speed_mps), CURVE_SPEED_DECIMALS)
}

/// Decimals of a reported curve speed (km/h): far below any step a request can ask for (1 km/h),
/// far above the last bits of a conversion.
const CURVE_SPEED_DECIMALS: i32 = 9;

/// Work an answer will take, in braking runs, for admission: a few runs to solve each curve
/// point and the enforcement's start, and with uncertainty a few screened quantiles of it.
pub fn planned_runs(q: &Question, speed_mps: f64, samples: Option<usize>) -> usize {
    const RUNS_PER_START: usize = 4;
    const QUANTILES: usize = 3;
    let points = curve_speeds_mps(q.target_speed_mps, speed_mps, q.curve_step_mps).len();
    RUNS_PER_START * (points + 1) + samples.map_or(0, |n| QUANTILES * n.min(super::screening::MIN_SCREENED_SAMPLES))
}

/// The verdict from the distances and the runs behind them.
pub fn status(enforcement_m: Option<f64>, warning_m: Option<f64>, runs: &RunVerdict) -> Status {
    let by_distance = match (enforcement_m, warning_m) {
        (None, _) => Status::Enforce,
        (Some(e), _) if e <= 0.0 => Status::Enforce,
        (_, Some(w)) if w <= 0.0 => Status::Warning,
        _ => Status::Clear,
    };
    runs.guard(by_distance, Status::Warning)
}

/// The enforcement answer for the train of `s` at its initial speed.
pub fn assess(s: &Scenario, q: &Question, budget: &Budget) -> Result<Answer, EngineError> {
    let v = s.initial_speed_mps;
    let u = s.uncertainty.clone();
    let mut notes = Vec::new();
    if u.is_none() {
        notes.push(format!(
            "the train has no uncertainty: the nominal braking distance was used, not the {} quantile",
            q.confidence
        ));
    }
    // The braking start x is one reaction run past the enforcement point e: e and the run
    // ending at x, by a fixed point on the run's distance (it barely depends on where it
    // starts over a few metres; four rounds settle it below a millimetre).
    let run_from = |e: f64| reaction_run(s, e, v, q.reaction_time_s);
    let reaction_to = |x: f64| {
        let mut e = x - v * q.reaction_time_s;
        for _ in 0..4 {
            e = x - run_from(e).distance_m;
        }
        (e, run_from(e))
    };
    let react_speed = |x: f64| reaction_to(x).1.end_speed_mps;
    // From here: the first step lands on target − braking distance from here (the definition
    // ptc.md retired, right on uniform track), and the secant corrects it for the profile.
    let mut start = solve_start_coarse_then_fine(s, q, &react_speed, 1.0, q.target_distance_m, 0.0, budget)?;
    let mut simulations = start.braking.simulations;
    let mut k = 1.0;
    let mut ci95: Option<[Option<f64>; 2]> = None;
    let mut sampling = None;
    let mut verdict = start.braking.verdict.clone();
    if let (Some(u), Some(_)) = (u.as_ref(), start.start_m) {
        // At the confidence: the quantile at a start, then the start re-solved with the nominal
        // distances scaled by the quantile's ratio to the nominal there, until the quantile
        // itself meets the target.
        let mut converged = false;
        for _ in 0..MAX_CONFIDENCE_ITERATIONS {
            let Some(x) = start.start_m else { break };
            let b = braking(&shifted(s, x, react_speed(x)), q.target_speed_mps, Some(u), q.confidence, budget)?;
            simulations += b.simulations;
            verdict = b.verdict.clone();
            sampling = b.sampling.clone();
            let (Some(dq), Some(dn)) = (b.distance_m, b.nominal_m) else {
                start = Start { start_m: None, braking: b, iterations: start.iterations, converged: true };
                converged = true;
                break;
            };
            ci95 = b.ci95_m;
            let r = x + dq - q.target_distance_m;
            if r > -CONFIDENCE_TOLERANCE_M && r <= ROUNDING_M {
                start = Start { start_m: Some(x), braking: b, iterations: start.iterations, converged: true };
                converged = true;
                break;
            }
            // The scaled start aims half the band short: the ratio drifts a little between starts,
            // and a quantile on the far side of the target costs one more sampled round.
            k = dq / dn;
            let aim = q.target_distance_m - 0.5 * CONFIDENCE_TOLERANCE_M;
            start = solve_start_coarse_then_fine(s, q, &react_speed, k, aim, x - r, budget)?;
            simulations += start.braking.simulations;
        }
        if !converged {
            notes.push(format!(
                "the braking start at the confidence did not converge to {CONFIDENCE_TOLERANCE_M} m in \
                 {MAX_CONFIDENCE_ITERATIONS} sampled quantiles: the last start, scaled from the nominal, was used"
            ));
        }
    }
    if !start.converged {
        notes.push(format!(
            "the braking start did not converge to {START_TOLERANCE_M} m in {MAX_START_ITERATIONS} runs: \
             the last start, moved back by its overrun, was used"
        ));
    }
    let braking_start_m = start.start_m;
    let braking_distance_m = braking_start_m.and(start.braking.distance_m);
    // The enforcement point: the braking start less the reaction run that ends there.
    let (enforcement_distance_m, reaction) = match braking_start_m {
        Some(x) => {
            let (e, run) = reaction_to(x);
            (Some(e), run)
        }
        None => (None, run_from(0.0)),
    };
    // The start each end of the quantile's interval gives: the same start + distance sum.
    let braking_start_ci95_m = ci95.map(|[lo, hi]| {
        let at = |d: Option<f64>| d.zip(braking_start_m.zip(braking_distance_m)).map(|(d, (x, bd))| x + bd - d);
        [at(hi), at(lo)]
    });
    let warning_distance_m = enforcement_distance_m.map(|e| e - v * q.warning_time_s);
    if let Some(e) = enforcement_distance_m.filter(|&e| e < 0.0) {
        notes.push(format!(
            "the brake should have been requested {:.1} m behind the train's front: braking now overruns the target",
            -e
        ));
    }
    if braking_start_m.is_none() {
        notes.push("the train does not get down to the target speed from any braking start".to_string());
    }
    let status = status(enforcement_distance_m, warning_distance_m, &verdict);
    notes.extend(verdict.caveat());
    // The curve: each point's start on the profile, from the nominal runs scaled by the ratio
    // the confidence quantile had at the braking start (one sampled start, not one per point).
    if u.is_some() && k != 1.0 {
        notes.push(format!(
            "the curve's braking distances are the nominal ones times {k:.4}, the confidence quantile's ratio to \
             the nominal at the braking start"
        ));
    }
    // The curve's points run at the distance fidelity, carried to the train's own model by the
    // ratio of the two nominal distances from the braking start.
    let curve_model = s.for_distance();
    let mut k_curve = k;
    if curve_model.fidelity() != s.fidelity() {
        if let (Some(x), Some(own_m)) = (braking_start_m, start.braking.nominal_m) {
            let b = braking(&shifted(&curve_model, x, react_speed(x)), q.target_speed_mps, None, q.confidence, budget)?;
            simulations += b.simulations;
            if let Some(d) = b.distance_m.filter(|&d| d > 0.0) {
                k_curve = k * own_m / d;
            }
        }
        notes.push(format!(
            "the curve's braking distances are {} runs times {:.5}, the ratio of the train's own nominal distance \
             from the braking start to that run's{}",
            curve_model.fidelity().name(),
            k_curve / k,
            if k != 1.0 { ", and times the confidence ratio above" } else { "" }
        ));
    }
    let speeds = curve_speeds_mps(q.target_speed_mps, v, q.curve_step_mps);
    let curve: Vec<(CurvePoint, usize)> = speeds
        .par_iter()
        .map(|&speed| {
            if speed <= q.target_speed_mps {
                let p = CurvePoint {
                    speed_kmh: curve_speed_kmh(speed),
                    braking_distance_m: Some(0.0),
                    braking_start_m: Some(q.target_distance_m),
                    iterations: 0,
                    wheel_lockup: false,
                };
                return Ok((p, 0));
            }
            // A braking distance grows about as the square of the speed shed: a first guess
            // from the braking start's own, which saves a run or two per point.
            let guess = match (braking_start_m, braking_distance_m) {
                (Some(_), Some(d)) => {
                    let vb = reaction.end_speed_mps;
                    let shed = (speed * speed - q.target_speed_mps.powi(2)) / (vb * vb - q.target_speed_mps.powi(2));
                    (q.target_distance_m - d * shed.max(0.0)).max(0.0)
                }
                _ => 0.0,
            };
            let st = solve_start(&curve_model, q, &|_| speed, k_curve, q.target_distance_m, guess, budget)?;
            let p = CurvePoint {
                speed_kmh: curve_speed_kmh(speed),
                braking_distance_m: st.start_m.and(st.braking.distance_m),
                braking_start_m: st.start_m,
                iterations: st.iterations,
                wheel_lockup: st.braking.verdict.wheel_lockup,
            };
            Ok((p, st.braking.simulations))
        })
        .collect::<Result<_, EngineError>>()?;
    simulations += curve.iter().map(|c| c.1).sum::<usize>();
    Ok(Answer {
        braking_start_m,
        braking_start_ci95_m,
        braking_start_speed_kmh: mps_to_kmh(reaction.end_speed_mps),
        braking_distance_m,
        reaction_distance_m: reaction.distance_m,
        enforcement_distance_m,
        warning_distance_m,
        status,
        stopped: verdict.stopped && braking_start_m.is_some(),
        not_stopped_reason: verdict.not_stopped_reason,
        wheel_lockup: verdict.wheel_lockup,
        lockup_vehicles: verdict.lockup_vehicles,
        basis: if u.is_some() { Basis::Confidence } else { Basis::Nominal },
        sampling,
        curve: curve.into_iter().map(|c| c.0).collect(),
        notes,
        simulations,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::engine::units::kmh_to_mps;
    use crate::engine::vehicle::VehicleParams;

    #[test]
    fn curve_speeds_run_from_target_to_current() {
        let v = curve_speeds_mps(0.0, kmh_to_mps(50.0), kmh_to_mps(20.0));
        let kmh: Vec<f64> = v.iter().map(|x| curve_speed_kmh(*x)).collect();
        assert_eq!(kmh, vec![0.0, 20.0, 40.0, 50.0]);
        let v = curve_speeds_mps(0.0, kmh_to_mps(20.0), kmh_to_mps(5.0));
        assert_eq!(curve_speed_kmh(v[3]), 15.0, "not {}", mps_to_kmh(v[3]));
        assert_eq!(curve_speeds_mps(5.0, 5.0, 1.0), vec![5.0]);
    }

    #[test]
    fn shifting_moves_every_position_input() {
        let mut s = Scenario::seed_notch(vec![VehicleParams::wagon_loaded()], 30.0, 0.3, 1);
        s.track.gradient_permille = vec![(0.0, 0.0), (1000.0, -10.0)];
        let p = shifted(&s, 400.0, 5.0);
        assert_eq!(p.track.gradient_permille, vec![(-400.0, 0.0), (600.0, -10.0)]);
        assert_eq!(p.track.gradient_at(0.0), s.track.gradient_at(400.0));
        assert_eq!(p.initial_speed_mps, 5.0);
    }

    #[test]
    fn reaction_run_holds_speed_on_level_and_climbs_and_gains_it_on_a_constant_descent() {
        let mut s = Scenario::seed_notch(vec![VehicleParams::wagon_loaded(); 3], 72.0, 0.3, 1);
        let r = reaction_run(&s, 100.0, 20.0, 2.0);
        assert!((r.distance_m - 40.0).abs() < 1e-9 && r.end_speed_mps == 20.0, "{r:?}");
        s.track.gradient_permille = vec![(-1e4, 10.0), (1e4, 10.0)];
        assert_eq!(reaction_run(&s, 100.0, 20.0, 2.0), r, "a climb does not slow the held speed");
        // A constant −10 ‰ under the whole train: a = g·sin(atan(0.01)) exactly, so
        // v = v0 + a·t and x = v0·t + a·t²/2 (the midpoint rule is exact here).
        s.track.gradient_permille = vec![(-1e4, -10.0), (1e4, -10.0)];
        let a = crate::engine::scenario::GRAVITY_MPS2 * 0.01f64.atan().sin();
        let r = reaction_run(&s, 100.0, 20.0, 2.0);
        assert!((r.end_speed_mps - (20.0 + 2.0 * a)).abs() < 1e-12, "{r:?}");
        assert!((r.distance_m - (40.0 + 2.0 * a)).abs() < 1e-10, "{r:?}");
    }

    #[test]
    fn verdicts_are_never_clear_on_a_slide_or_a_run_that_did_not_stop() {
        let ok = RunVerdict { stopped: true, runs: 1, ..Default::default() };
        let slid = RunVerdict { wheel_lockup: true, lockup_vehicles: vec![3], ..ok.clone() };
        assert_eq!(status(Some(500.0), Some(200.0), &ok), Status::Clear);
        assert_eq!(status(Some(500.0), Some(200.0), &slid), Status::Warning);
        assert_eq!(status(Some(-1.0), Some(-200.0), &slid), Status::Enforce);
        let not_stopped = RunVerdict { stopped: false, ..ok };
        assert_eq!(status(Some(500.0), Some(200.0), &not_stopped), Status::Warning);
    }
}
