//! Runs a scenario to standstill and turns the trajectory into a [`Prediction`].

mod observer;
mod record;

use super::model::full::FullModel;
use super::model::reduced::ReducedModel;
use super::model::rigid::RigidModel;
use super::model::{Observation, TrainModel};
use super::prediction::{NotStoppedReason, Prediction};
use super::scenario::{Fidelity, Scenario, SolverKind};
use super::solver::{explicit, rosenbrock, Deadline, Flow, Settings, SolveError, Stats, StepView};
use super::units::KMH_PER_MPS;
use observer::Observer;
use record::Recorder;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

/// Coupler force limit (kN). Ch. 5.3.3 (its "24.7 kips" is a slip for 247 kips).
pub const COUPLER_LIMIT_KN: f64 = 1100.0;
/// An axle at `F_cr/(μN)` at or above this counts as at the adhesion limit.
pub const ADHESION_LIMIT: f64 = 0.999;
/// Time at the adhesion limit beyond which the axle counts as locked (s), api.md.
pub const LOCKUP_DWELL_S: f64 = 0.25;
/// Creep statistics (peaks, creepage, time at the limit, lock-up) are taken while the axle
/// moves faster than this (m/s, 0.5 km/h). Slower, the train is coming to rest: a wheel held
/// by its brake stops turning a moment before the suspension has settled, which is no slide.
pub const CREEP_STATS_MIN_SPEED_MPS: f64 = 0.5 / KMH_PER_MPS;

/// Wall-time allowance for the simulations of one request, and a count of the simulations it
/// started (for a 504 that names the work done, and for metrics). Clones share the count and
/// the cancellation flag: a caller that no longer wants the answer (its client went away)
/// calls [`Budget::cancel`], and every run under the budget stops at its next deadline check.
#[derive(Clone, Debug, Default)]
pub struct Budget {
    /// Give up with [`EngineError::Budget`] after this instant.
    pub deadline: Option<Instant>,
    /// Simulations started, by the fidelity that ran them ([`Budget::FIDELITIES`]'s order).
    runs: Arc<[AtomicUsize; 4]>,
    cancelled: Arc<AtomicBool>,
}

impl Budget {
    /// No limit.
    pub fn unlimited() -> Self {
        Self::default()
    }
    /// A limit from now.
    pub fn from_now(d: Duration) -> Self {
        Self { deadline: Some(Instant::now() + d), ..Self::default() }
    }
    /// The fidelities a run can have once `auto` is resolved, in the order they are counted.
    pub const FIDELITIES: [Fidelity; 4] = [Fidelity::Full, Fidelity::Hybrid, Fidelity::Reduced, Fidelity::Rigid];

    /// Simulations started under this budget.
    pub fn runs_started(&self) -> usize {
        self.runs.iter().map(|r| r.load(Ordering::Relaxed)).sum()
    }

    /// Simulations started under this budget at each fidelity.
    pub fn runs_by_fidelity(&self) -> [(Fidelity, usize); 4] {
        std::array::from_fn(|i| (Self::FIDELITIES[i], self.runs[i].load(Ordering::Relaxed)))
    }

    fn count_run(&self, fidelity: Fidelity) {
        let i = Self::FIDELITIES.iter().position(|f| *f == fidelity).unwrap_or(0);
        self.runs[i].fetch_add(1, Ordering::Relaxed);
    }
    /// Gives up every run under this budget (and its clones) at its next deadline check, as
    /// if the deadline had passed.
    pub fn cancel(&self) {
        self.cancelled.store(true, Ordering::Relaxed);
    }
    /// Whether [`Budget::cancel`] was called.
    pub fn is_cancelled(&self) -> bool {
        self.cancelled.load(Ordering::Relaxed)
    }
    /// What the solver's deadline checks test.
    fn solver_deadline(&self) -> Deadline {
        Deadline { at: self.deadline, cancelled: self.cancelled.clone() }
    }
}

/// Why a prediction could not be made.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum EngineError {
    /// The wall-time budget ran out before the train stopped.
    #[error("simulation exceeded its wall-time budget ({steps} steps, {simulated_s:.2} s simulated)")]
    Budget {
        /// Steps taken.
        steps: usize,
        /// Simulated time reached (s).
        simulated_s: f64,
    },
    /// The integrator failed; a model or numerics defect, not the caller's.
    #[error("integration failed: {0}")]
    Solver(SolveError),
}

impl From<SolveError> for EngineError {
    fn from(e: SolveError) -> Self {
        match e {
            SolveError::Budget { steps, t_s } => EngineError::Budget { steps, simulated_s: t_s },
            other => EngineError::Solver(other),
        }
    }
}

/// Simulates a scenario to standstill (or a cap) and reports the prediction. With
/// `s.uncertainty`, the nominal run carries the distribution of its samples
/// ([`crate::engine::ptc::uncertainty::sample_distances`]), which run on the current rayon pool.
pub fn predict(s: &Scenario, budget: &Budget) -> Result<Prediction, EngineError> {
    if let Some(u) = &s.uncertainty {
        let nominal = Scenario { uncertainty: None, ..s.clone() };
        let mut p = predict(&nominal, budget)?;
        let samples = crate::engine::ptc::uncertainty::sample_distances(&nominal, u, p.stopping_distance_m, budget)?;
        p.distribution = Some(crate::engine::ptc::distribution::summarize(p.stopping_distance_m, &samples, u));
        return Ok(p);
    }
    match s.fidelity() {
        Fidelity::Reduced => run(&ReducedModel::new(s), s, budget),
        Fidelity::Rigid => run_rigid(s, budget),
        Fidelity::Full | Fidelity::Hybrid | Fidelity::Auto => run(&FullModel::new(s), s, budget),
    }
}

/// Repeats of a rigid run with more wagons evaluated one by one, after which every vehicle is.
const RIGID_REPEATS: usize = 2;

/// A run at rigid fidelity: repeated with the wagons its group found at their adhesion limit
/// evaluated one by one (where they slide), until none is found; after [`RIGID_REPEATS`], with
/// every vehicle one by one.
fn run_rigid(s: &Scenario, budget: &Budget) -> Result<Prediction, EngineError> {
    let mut single: Vec<usize> = Vec::new();
    for _ in 0..RIGID_REPEATS {
        let model = RigidModel::new(s, &single);
        let p = run(&model, s, budget)?;
        let slid = model.group_slid();
        if slid.is_empty() {
            return Ok(p);
        }
        single.extend(slid);
    }
    let every: Vec<usize> = (0..s.vehicles.len()).collect();
    run(&RigidModel::new(s, &every), s, budget)
}

/// Simulates a scenario on a model built from it (for procedures that wrap a model, such as
/// the calibration's ramp test) and reports the prediction.
pub fn predict_on(model: &dyn TrainModel, s: &Scenario, budget: &Budget) -> Result<Prediction, EngineError> {
    run(model, s, budget)
}

fn run(model: &dyn TrainModel, s: &Scenario, budget: &Budget) -> Result<Prediction, EngineError> {
    budget.count_run(s.fidelity());
    let started = Instant::now();
    let y0 = model.initial_state();
    let n = y0.len();
    let mut f0 = vec![0.0; n];
    model.rhs(0.0, &y0, &mut f0);
    let first = model.observe(0.0, &y0, &f0);
    let mut observer = Observer {
        model,
        s,
        rec: Recorder::new(s, &model.axle_counts(), &first),
        weights: model.momentum_weights().to_vec(),
        front: model.front_position_index(),
        steepest_fall: s.track.steepest_fall_permille(),
        // The first observation's storage, its rows overwritten at every step.
        obs: first,
        ybuf: vec![0.0; n],
        fbuf: vec![0.0; n],
        sample: Observation::default(),
        unheld: None,
    };
    let (stats, method) = integrate(model, s, budget, &y0, &mut |v: &mut StepView| observer.step(v))?;
    observer.settle_holding();
    let mut rec = observer.rec;
    if rec.stop.is_none() && rec.not_stopped.is_none() {
        // Still moving at the time cap: on a grade the brakes cannot hold at rest the train
        // would never stop; otherwise it was only slow. (The sign of the last step's mean
        // acceleration, near zero while creeping, flipped between the two.)
        let falling = rec.last.energy.is_some() && !rec.last.holds && observer.steepest_fall < 0.0;
        rec.not_stopped =
            Some(if falling { NotStoppedReason::GradientBeyondBrakes } else { NotStoppedReason::TimeCap });
    }
    let wall_ms = started.elapsed().as_secs_f64() * 1e3;
    Ok(rec.into_prediction(s, model.measurement(), stats, method, n, wall_ms))
}

/// The mean speed past which a run counts as a runaway (m/s): half as fast again as the start
/// (at least 1 m/s) plus 5 m/s. Also the fastest the largest step allows for
/// ([`largest_step_s`]).
pub(crate) fn runaway_speed_mps(s: &Scenario) -> f64 {
    s.initial_speed_mps.max(1.0) * 1.5 + 5.0
}

/// The implicit method's largest step (s): 10 s, or less where the track or the adhesion
/// changes along the way, so that no step carries the train over more than half of the
/// shortest row spacing or curve (at the highest speed before the run counts as a runaway), and
/// never less than 2 s, a step short beside any braking stop's length. A step is otherwise
/// limited by its error estimate alone, which can step over a feature none of its stages lands
/// in; on long stretches at constant input (most of a long train's stop) a fixed 2 s cap would
/// be the only limit.
pub(crate) fn largest_step_s(s: &Scenario) -> f64 {
    let spacing = |xs: &mut dyn Iterator<Item = f64>| {
        let xs: Vec<f64> = xs.collect();
        xs.windows(2).map(|w| w[1] - w[0]).fold(f64::INFINITY, f64::min)
    };
    let mut shortest_m = spacing(&mut s.track.gradient_permille.iter().map(|r| r.0));
    for c in &s.track.curves {
        shortest_m = shortest_m.min(c.to_m - c.from_m);
    }
    let mut starts: Vec<(f64, f64)> = s.track.curves.iter().map(|c| (c.from_m, c.to_m)).collect();
    starts.sort_by(|a, b| a.0.total_cmp(&b.0));
    for w in starts.windows(2) {
        shortest_m = shortest_m.min(w[1].0 - w[0].1);
    }
    if let super::adhesion::Adhesion::ByDistance(t) = &s.adhesion {
        shortest_m = shortest_m.min(spacing(&mut t.rows.iter().map(|r| r.0)));
    }
    (0.5 * shortest_m.max(0.0) / runaway_speed_mps(s)).clamp(2.0, 10.0)
}

/// Runs the scenario's integrator with the observer; returns its statistics and name.
fn integrate(
    model: &dyn TrainModel,
    s: &Scenario,
    budget: &Budget,
    y0: &[f64],
    observer: &mut dyn FnMut(&mut StepView) -> Flow,
) -> Result<(Stats, &'static str), EngineError> {
    let settings = |h_max: f64, max_steps: usize| Settings {
        rtol: s.model.rtol,
        t_end: s.model.max_time_s,
        h_max,
        max_steps,
        deadline: Some(budget.solver_deadline()),
    };
    Ok(match s.model.solver {
        SolverKind::Implicit => (
            rosenbrock::integrate(model, 0.0, y0, &settings(largest_step_s(s), 2_000_000), observer)?,
            rosenbrock::NAME,
        ),
        SolverKind::ExplicitReference => {
            (explicit::integrate(model, 0.0, y0, &settings(1e-3, 200_000_000), observer)?, "dopri5")
        }
    })
}

#[cfg(test)]
mod tests {
    use super::largest_step_s;
    use crate::engine::adhesion::Adhesion;
    use crate::engine::table::{Interpolation, Table};
    use crate::engine::track::Curve;
    use crate::engine::vehicle::VehicleParams;
    use crate::engine::Scenario;

    fn notch() -> Scenario {
        Scenario::seed_notch(vec![VehicleParams::locomotive_sd90mac(), VehicleParams::wagon_loaded()], 54.0, 0.4, 2)
    }

    #[test]
    fn the_step_limit_opens_only_where_nothing_changes_along_the_track() {
        assert_eq!(largest_step_s(&notch()), 10.0);
        // 54 km/h: at most 1.5 · 15 + 5 = 27.5 m/s, so a 300 m curve allows 150 / 27.5 s.
        let mut s = notch();
        s.track.curves.push(Curve { from_m: 100.0, to_m: 400.0, radius_m: 500.0 });
        assert!((largest_step_s(&s) - 150.0 / 27.5).abs() < 1e-12);
        // μ rows 20 m apart: back to the 2 s floor.
        let mut s = notch();
        s.adhesion = Adhesion::ByDistance(Table {
            rows: vec![(0.0, 0.3), (20.0, 0.2), (40.0, 0.3)],
            interpolation: Interpolation::Step,
        });
        assert_eq!(largest_step_s(&s), 2.0);
        let mut s = notch();
        s.track.gradient_permille = vec![(0.0, 0.0), (50.0, 5.0)];
        assert_eq!(largest_step_s(&s), 2.0);
    }
}
