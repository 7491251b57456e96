//! Runs a scenario to standstill and turns the trajectory into a [`Prediction`].

use super::control::{Arrangement, MracParams, PidParams};
use super::model::full::FullModel;
use super::model::reduced::ReducedModel;
use super::model::{Observation, TrainModel, WorkTerms};
use super::prediction::{
    ControllerReport, CouplerPeak, EnergyAudit, NotStoppedReason, Prediction, SolverReport, Trace,
};
use super::scenario::{Control, Fidelity, Scenario, SolverKind};
use super::solver::{explicit, rosenbrock, Flow, Settings, SolveError, Stats, StepView};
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
pub const CREEP_STATS_MIN_SPEED_MPS: f64 = 0.5 / 3.6;

/// Wall-time allowance for one simulation.
#[derive(Clone, Copy, Debug, Default)]
pub struct Budget {
    /// Give up with [`EngineError::Budget`] after this instant.
    pub deadline: Option<Instant>,
}

impl Budget {
    /// No limit.
    pub fn unlimited() -> Self {
        Self { deadline: None }
    }
    /// A limit from now.
    pub fn from_now(d: Duration) -> Self {
        Self { deadline: Some(Instant::now() + d) }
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
    Solver(String),
}

impl From<SolveError> for EngineError {
    fn from(e: SolveError) -> Self {
        match e {
            SolveError::Budget { steps, t_s } => EngineError::Budget { steps, simulated_s: t_s },
            other => EngineError::Solver(other.to_string()),
        }
    }
}

/// Everything the run accumulates step by step.
struct Recorder {
    peak_by_axle: Vec<Vec<f64>>,
    max_creepage: f64,
    at_limit_s: f64,
    dwell: Vec<Vec<f64>>,
    /// Whether each axle was at the adhesion limit at the previous step end.
    was_at_limit: Vec<Vec<bool>>,
    any_was_at_limit: bool,
    lockup: bool,
    lockup_creepage: f64,
    buff: Vec<(f64, f64, f64)>,
    draft: Vec<(f64, f64, f64)>,
    stop: Option<(f64, f64)>,
    not_stopped: Option<NotStoppedReason>,
    last_t: f64,
    last_pos: f64,
    last_speed: f64,
    trace: Option<(f64, f64, Trace)>,
    first: Option<Observation>,
    /// Mean acceleration at the last step end (m/s²).
    last_accel: f64,
    /// Kinetic and elastic energy and the work terms at the last step end.
    last_energy: Option<(f64, f64, Option<WorkTerms>)>,
    /// Per controller: ∫e² dt and unsaturated time after 10 s, saturated time.
    tracking: Vec<(f64, f64, f64)>,
}

/// Tracking is judged after the brake application transient (ch. 5 check).
const TRACKING_FROM_S: f64 = 10.0;

impl Recorder {
    fn record(&mut self, o: &Observation, t: f64, dt: f64) {
        // Time at the limit by the trapezoid rule over the step's two ends: a μ step lands on
        // a step boundary, and the step before it must not count as spent at the limit.
        let mut any_at_limit = false;
        for (v, axles) in o.normalized_creep.iter().enumerate() {
            for (q, &f) in axles.iter().enumerate() {
                let at = f >= ADHESION_LIMIT && o.axle_speed_mps[v][q] > CREEP_STATS_MIN_SPEED_MPS;
                let share = 0.5 * (at as u8 as f64 + self.was_at_limit[v][q] as u8 as f64);
                self.was_at_limit[v][q] = at;
                if o.axle_speed_mps[v][q] <= CREEP_STATS_MIN_SPEED_MPS {
                    self.dwell[v][q] = 0.0;
                    continue;
                }
                any_at_limit |= at;
                let p = &mut self.peak_by_axle[v][q];
                *p = p.max(f);
                let xi = o.creepage[v][q].abs();
                self.max_creepage = self.max_creepage.max(xi);
                if xi > self.lockup_creepage {
                    self.lockup = true;
                }
                let d = &mut self.dwell[v][q];
                if at {
                    *d += share * dt;
                    if *d > LOCKUP_DWELL_S {
                        self.lockup = true;
                    }
                } else {
                    *d = 0.0;
                }
            }
        }
        self.at_limit_s += 0.5 * (any_at_limit as u8 as f64 + self.any_was_at_limit as u8 as f64) * dt;
        self.any_was_at_limit = any_at_limit;
        if t > TRACKING_FROM_S {
            if self.tracking.len() < o.controllers.len() {
                self.tracking.resize(o.controllers.len(), (0.0, 0.0, 0.0));
            }
            for (k, c) in o.controllers.iter().enumerate() {
                let tr = &mut self.tracking[k];
                if c.saturated {
                    tr.2 += dt;
                } else {
                    let e = c.plant_output - c.reference_output;
                    tr.0 += e * e * dt;
                    tr.1 += dt;
                }
            }
        }
        for (c, &f) in o.coupler_force_n.iter().enumerate() {
            let kn = f / 1000.0;
            if -kn > self.buff[c].0 {
                self.buff[c] = (-kn, t, o.front_position_m);
            }
            if kn > self.draft[c].0 {
                self.draft[c] = (kn, t, o.front_position_m);
            }
        }
    }
}

/// Simulates a scenario to standstill (or a cap) and reports the prediction.
pub fn predict(s: &Scenario, budget: &Budget) -> Result<Prediction, EngineError> {
    match s.model.fidelity {
        Fidelity::Full => run(&FullModel::new(s), s, budget),
        Fidelity::Reduced => run(&ReducedModel::new(s), s, budget),
    }
}

fn run(model: &dyn TrainModel, s: &Scenario, budget: &Budget) -> Result<Prediction, EngineError> {
    let started = Instant::now();
    let y0 = model.initial_state();
    let n = y0.len();
    let mut f0 = vec![0.0; n];
    model.rhs(0.0, &y0, &mut f0);
    let first = model.observe(0.0, &y0, &f0);
    let axles = model.axle_counts();
    let ncp = first.coupler_force_n.len();
    let v_stop = s.model.low_speed_mps;
    let v0 = s.initial_speed_mps;
    let mut rec = Recorder {
        peak_by_axle: axles.iter().map(|&k| vec![0.0; k]).collect(),
        max_creepage: 0.0,
        at_limit_s: 0.0,
        dwell: axles.iter().map(|&k| vec![0.0; k]).collect(),
        was_at_limit: axles.iter().map(|&k| vec![false; k]).collect(),
        any_was_at_limit: false,
        lockup: false,
        lockup_creepage: s.model.lockup_creepage,
        buff: vec![(0.0, 0.0, 0.0); ncp],
        draft: vec![(0.0, 0.0, 0.0); ncp],
        stop: None,
        not_stopped: None,
        last_t: 0.0,
        last_pos: 0.0,
        last_speed: v0,
        trace: s.output.trace_interval_s.map(|dt| (dt, 0.0, Trace::default())),
        first: None,
        last_accel: 0.0,
        last_energy: None,
        tracking: Vec::new(),
    };
    rec.record(&first, 0.0, 0.0);
    if let Some((_, _, tr)) = rec.trace.as_mut() {
        push_sample(tr, 0.0, &first);
    }
    rec.first = Some(first);
    let weights = model.momentum_weights().to_vec();
    let front = model.front_position_index();
    let steepest_fall = s.track.steepest_fall_permille();
    let mut ybuf = vec![0.0; n];
    let mut fbuf = vec![0.0; n];
    let mut obs = Observation::default();
    let mut sample = Observation::default();

    let mut observer = |v: &mut StepView| -> Flow {
        if v.landed {
            // The step ends where an input jumps (a μ step, say): close the step with the
            // left-side values, then open the next one with the right-side values at no cost
            // in time.
            model.observe_into(v.t1 - 1e-9 * (v.t1 - v.t0), v.y1, v.f1, &mut obs);
            rec.record(&obs, v.t1, v.t1 - v.t0);
            model.observe_into(v.t1, v.y1, v.f1, &mut obs);
            rec.record(&obs, v.t1, 0.0);
        } else {
            model.observe_into(v.t1, v.y1, v.f1, &mut obs);
            rec.record(&obs, v.t1, v.t1 - v.t0);
        }
        rec.last_accel = obs.mean_accel_mps2;
        rec.last_energy = Some((obs.kinetic_energy_j, obs.elastic_energy_j, obs.work_j));
        let speed_at = |v: &StepView, t: f64| weights.iter().map(|&(i, w)| w * v.interp(i, t)).sum::<f64>();
        let stop_here = obs.mean_speed_mps <= v_stop;
        let t_cut = if stop_here {
            // Bisection on the cubic interpolant for the mean speed reaching v_stop.
            let (mut a, mut b) = (v.t0, v.t1);
            for _ in 0..60 {
                let m = 0.5 * (a + b);
                if speed_at(v, m) > v_stop {
                    a = m;
                } else {
                    b = m;
                }
            }
            0.5 * (a + b)
        } else {
            v.t1
        };
        if let Some((dt, next, tr)) = rec.trace.as_mut() {
            while *next + *dt <= t_cut + 1e-12 {
                *next += *dt;
                v.state_at(*next, &mut ybuf);
                model.rhs(*next, &ybuf, &mut fbuf);
                model.observe_into(*next, &ybuf, &fbuf, &mut sample);
                push_sample(tr, *next, &sample);
            }
        }
        if stop_here {
            let h = 1e-6 * (v.t1 - v.t0).max(1e-9);
            let t_lo = (t_cut - h).max(v.t0);
            let t_hi = (t_cut + h).min(v.t1);
            let accel = (speed_at(v, t_hi) - speed_at(v, t_lo)) / (t_hi - t_lo);
            let vs = speed_at(v, t_cut).max(0.0);
            let x = v.interp(front, t_cut);
            // The last v_low²/(2a) metres at the deceleration reached at v_low.
            let (dx, dt) = if accel < 0.0 { (vs * vs / (-2.0 * accel), vs / -accel) } else { (0.0, 0.0) };
            rec.stop = Some((x + dx, t_cut + dt));
            rec.last_t = t_cut;
            rec.last_pos = x;
            rec.last_speed = vs;
            return Flow::Stop;
        }
        rec.last_t = v.t1;
        rec.last_pos = obs.front_position_m;
        rec.last_speed = obs.mean_speed_mps;
        let runaway = obs.mean_speed_mps > v0.max(1.0) * 1.5 + 5.0;
        let capped = obs.front_position_m > s.model.max_distance_m;
        let gaining =
            obs.mean_accel_mps2 >= 0.0 && v.t1 > s.braking.application.delay_s + s.braking.application.ramp_s + 30.0;
        if runaway || (gaining && steepest_fall < 0.0 && capped) {
            rec.not_stopped = Some(NotStoppedReason::GradientBeyondBrakes);
            return Flow::Stop;
        }
        if capped {
            rec.not_stopped = Some(NotStoppedReason::DistanceCap);
            return Flow::Stop;
        }
        Flow::Continue
    };

    let (stats, method): (Stats, &str) = match s.model.solver {
        SolverKind::Implicit => {
            let st = Settings {
                rtol: s.model.rtol,
                t_end: s.model.max_time_s,
                h_max: 2.0,
                max_steps: 2_000_000,
                deadline: budget.deadline,
            };
            (rosenbrock::integrate(model, 0.0, &y0, &st, &mut observer)?, "rosenbrock23")
        }
        SolverKind::ExplicitReference => {
            let st = Settings {
                rtol: s.model.rtol,
                t_end: s.model.max_time_s,
                h_max: 1e-3,
                max_steps: 200_000_000,
                deadline: budget.deadline,
            };
            (explicit::integrate(model, 0.0, &y0, &st, &mut observer)?, "dopri5")
        }
    };
    if rec.stop.is_none() && rec.not_stopped.is_none() {
        let falling = rec.last_energy.is_some() && rec.last_accel >= 0.0 && steepest_fall < 0.0;
        rec.not_stopped =
            Some(if falling { NotStoppedReason::GradientBeyondBrakes } else { NotStoppedReason::TimeCap });
    }
    let wall_ms = started.elapsed().as_secs_f64() * 1e3;
    let coupler_envelope: Vec<CouplerPeak> = (0..ncp)
        .map(|c| CouplerPeak {
            coupler: c + 1,
            max_buff_kn: rec.buff[c].0,
            max_draft_kn: rec.draft[c].0,
            max_buff_time_s: rec.buff[c].1,
            max_buff_position_m: rec.buff[c].2,
            max_draft_time_s: rec.draft[c].1,
            max_draft_position_m: rec.draft[c].2,
        })
        .collect();
    let max_coupler = coupler_envelope.iter().map(|c| c.max_buff_kn.max(c.max_draft_kn)).fold(0.0, f64::max);
    let energy_audit = match (&rec.first, &rec.last_energy) {
        (Some(a), Some((ke1, pe1, work))) => work.map(|w| {
            let ke = a.kinetic_energy_j - ke1;
            let pe = pe1 - a.elastic_energy_j;
            EnergyAudit {
                kinetic_lost_j: ke,
                elastic_gained_j: pe,
                brakes_j: w.brakes_j,
                resistance_j: w.resistance_j,
                creep_j: w.creep_j,
                dampers_j: w.dampers_j,
                relative_imbalance: (ke - pe - w.total()) / ke,
            }
        }),
        _ => None,
    };
    let trace = rec.trace.take().map(|t| t.2);
    let law = match &s.braking.control {
        Control::Mrac(m) => Some(("mrac", m.arrangement)),
        Control::Pid(p) => Some(("pid", p.arrangement)),
        Control::Notch { .. } | Control::TorqueRamp { .. } => None,
    };
    let rms = |t: &(f64, f64, f64)| (t.1 > 0.0).then(|| (t.0 / t.1).sqrt());
    let controller = law.map(|(kind, arrangement)| ControllerReport {
        law: kind.to_string(),
        arrangement: match arrangement {
            Arrangement::PerAxle => "per_axle",
            Arrangement::FirstAxle => "first_axle",
        }
        .to_string(),
        // The PID, and every controller of the reduced model, has no estimator states: they
        // read calibrated or ideal.
        measurement: match (&s.braking.control, s.model.fidelity) {
            (Control::Mrac(m), Fidelity::Full) => m.measurement.name(),
            (Control::Mrac(MracParams { measurement, .. }) | Control::Pid(PidParams { measurement, .. }), _)
                if measurement.uses_curve() =>
            {
                "calibrated"
            }
            _ => "ideal",
        }
        .to_string(),
        controllers: rec.first.as_ref().map(|o| o.controllers.len()).unwrap_or(0),
        tracking_rms: rec.tracking.first().and_then(rms),
        worst_tracking_rms: rec.tracking.iter().filter_map(rms).reduce(f64::max),
        saturated_time_s: rec.tracking.first().map(|t| t.2).unwrap_or(0.0),
    });
    Ok(Prediction {
        stopping_distance_m: rec.stop.map(|s| s.0),
        stopping_time_s: rec.stop.map(|s| s.1),
        stopped: rec.stop.is_some(),
        not_stopped_reason: rec.not_stopped,
        distance_travelled_m: rec.stop.map(|s| s.0).unwrap_or(rec.last_pos),
        simulated_time_s: rec.stop.map(|s| s.1).unwrap_or(rec.last_t),
        initial_speed_kmh: v0 * 3.6,
        max_normalized_creep: rec.peak_by_axle.iter().flatten().copied().fold(0.0, f64::max),
        peak_normalized_creep_by_axle: rec.peak_by_axle,
        wheel_lockup: rec.lockup,
        adhesion_limit_time_s: rec.at_limit_s,
        max_creepage: rec.max_creepage,
        coupler_envelope,
        max_coupler_force_kn: max_coupler,
        coupler_limit_kn: COUPLER_LIMIT_KN,
        coupler_limit_exceeded: max_coupler > COUPLER_LIMIT_KN,
        cache: None,
        model_version: super::MODEL_VERSION.to_string(),
        solver: SolverReport {
            method: method.to_string(),
            rtol: s.model.rtol,
            steps: stats.steps,
            rejected_steps: stats.rejected_steps,
            rhs_evals: stats.rhs_evals,
            jacobian_evals: stats.jacobian_evals,
            lu_factorizations: stats.lu_factorizations,
            states: n,
            wall_time_ms: wall_ms,
        },
        trace,
        energy_audit,
        controller,
    })
}

fn push_sample(tr: &mut Trace, t: f64, o: &Observation) {
    tr.time_s.push(t);
    tr.distance_m.push(o.front_position_m);
    tr.speed_kmh.push(o.mean_speed_mps * 3.6);
    let first_axle = |m: &Vec<Vec<f64>>| m.first().and_then(|a| a.first()).copied().unwrap_or(0.0);
    tr.braking_torque_nm.push(first_axle(&o.dynamic_torque_nm) + first_axle(&o.air_torque_nm));
    if let Some(i) = o.motor_current_a {
        tr.motor_current_a.push(i);
    }
    if let Some(f) = o.excitation_frequency_hz {
        tr.excitation_frequency_hz.push(f);
    }
    tr.normalized_creep.push(first_axle(&o.normalized_creep));
    tr.max_normalized_creep.push(o.normalized_creep.iter().flatten().copied().fold(0.0, f64::max));
    tr.mu.push(first_axle(&o.mu));
    tr.coupler_force_kn.push(o.coupler_force_n.iter().map(|f| f / 1000.0).collect());
    tr.creepage.push(first_axle(&o.creepage));
    tr.normal_load_kn.push(first_axle(&o.axle_load_n) / 1000.0);
    if let Some(c) = o.controllers.first() {
        tr.reference_output.push(c.reference_output);
        tr.reference_input.push(c.reference_input);
        tr.command.push(c.command);
        tr.phi1.push(c.phi1);
        tr.phi2.push(c.phi2);
        tr.measured_output.push(c.measured_output);
        if let Some(x) = c.n_over_s_t_per_m {
            tr.n_over_s_t_per_m.push(x);
        }
    }
}
