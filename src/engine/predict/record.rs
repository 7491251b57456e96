//! What a run accumulates step by step, and the prediction made of it.

use super::{ADHESION_LIMIT, COUPLER_LIMIT_KN, CREEP_STATS_MIN_SPEED_MPS, LOCKUP_DWELL_S};
use crate::engine::control::MeasurementKind;
use crate::engine::model::{Observation, PerAxle, WorkTerms};
use crate::engine::prediction::{
    ControlLaw, ControllerReport, CouplerPeak, EnergyAudit, NotStoppedReason, PneumaticReport, Prediction,
    SolverReport, Trace,
};
use crate::engine::scenario::{Control, Fidelity, Scenario};
use crate::engine::solver::Stats;
use crate::engine::units::mps_to_kmh;

/// Tracking is judged after the brake application transient (ch. 5 check).
pub(super) const TRACKING_FROM_S: f64 = 10.0;

/// The largest force one coupler saw in one direction, and when and where.
#[derive(Clone, Copy, Debug, Default)]
pub(super) struct Peak {
    /// Magnitude (kN).
    pub(super) force_kn: f64,
    /// Time (s).
    pub(super) time_s: f64,
    /// Front of the train then (m).
    pub(super) position_m: f64,
}

impl Peak {
    pub(super) fn update(&mut self, force_kn: f64, time_s: f64, position_m: f64) {
        if force_kn > self.force_kn {
            *self = Peak { force_kn, time_s, position_m };
        }
    }
}

/// One controller's tracking after [`TRACKING_FROM_S`].
#[derive(Clone, Copy, Debug, Default)]
pub(super) struct Tracking {
    /// ∫(y_p − y_m)² dt over the unsaturated time (s).
    pub(super) error_sq_s: f64,
    /// Time with the command inside (0, 1) (s).
    pub(super) unsaturated_s: f64,
    /// Time with the command saturated (s).
    pub(super) saturated_s: f64,
}

impl Tracking {
    /// RMS of y_p − y_m while unsaturated, if it ever was.
    pub(super) fn rms(&self) -> Option<f64> {
        (self.unsaturated_s > 0.0).then(|| (self.error_sq_s / self.unsaturated_s).sqrt())
    }
}

/// Creep statistics over all axles, vehicle by vehicle, front first.
pub(super) struct Creep {
    pub(super) peak_by_axle: PerAxle,
    pub(super) max_creepage: f64,
    /// Time any axle spent at the adhesion limit (s).
    pub(super) at_limit_s: f64,
    /// Time each axle has been at the limit without a break (s).
    pub(super) dwell: PerAxle,
    /// Whether each axle was at the adhesion limit at the previous step end.
    pub(super) was_at_limit: PerAxle<bool>,
    pub(super) any_was_at_limit: bool,
    pub(super) lockup: bool,
    /// Whether each vehicle had a wheel that slid.
    pub(super) locked_vehicle: Vec<bool>,
    /// Creepage beyond which an axle counts as sliding (-).
    pub(super) lockup_creepage: f64,
    /// A distance-only run ([`crate::engine::scenario::OutputOptions::distance_only`]): a
    /// uniformly rolling vehicle's rows are not written, and it has nothing to record.
    pub(super) distance_only: bool,
}

impl Creep {
    pub(super) fn new(axles: &[usize], lockup_creepage: f64, distance_only: bool) -> Self {
        Self {
            peak_by_axle: PerAxle::zeros(axles),
            max_creepage: 0.0,
            at_limit_s: 0.0,
            dwell: PerAxle::zeros(axles),
            was_at_limit: PerAxle::zeros(axles),
            any_was_at_limit: false,
            lockup: false,
            locked_vehicle: vec![false; axles.len()],
            lockup_creepage,
            distance_only,
        }
    }

    pub(super) fn record(&mut self, o: &Observation, dt: f64) {
        // Time at the limit by the trapezoid rule over the step's two ends: a μ step lands on
        // a step boundary, and the step before it must not count as spent at the limit.
        let mut any_at_limit = false;
        // Vehicle by vehicle through its rows (a long reduced consist has hundreds of axles
        // per step end, and indexing each row twice per axle cost more than the arithmetic),
        // the running maximum and the flags in locals rather than read and written through
        // `self` for every axle.
        let (lockup_creepage, mut max_creepage, mut lockup) = (self.lockup_creepage, self.max_creepage, self.lockup);
        for (v, axles) in o.normalized_creep.iter().enumerate() {
            let k = axles.len();
            if o.rolling_uniformly.get(v).copied().unwrap_or(false) && (self.distance_only || self.record_rolling(v, o))
            {
                continue;
            }
            let rows = axles.iter().zip(&o.axle_speed_mps[v][..k]).zip(&o.creepage[v][..k]);
            let state =
                self.was_at_limit[v][..k].iter_mut().zip(&mut self.dwell[v][..k]).zip(&mut self.peak_by_axle[v][..k]);
            let mut locked = false;
            for (((&f, &speed_mps), &xi), ((was_at_limit, d), p)) in rows.zip(state) {
                let at = f >= ADHESION_LIMIT && speed_mps > CREEP_STATS_MIN_SPEED_MPS;
                let share = 0.5 * (at as u8 as f64 + *was_at_limit as u8 as f64);
                *was_at_limit = at;
                if speed_mps <= CREEP_STATS_MIN_SPEED_MPS {
                    *d = 0.0;
                    continue;
                }
                any_at_limit |= at;
                *p = p.max(f);
                let xi = xi.abs();
                max_creepage = max_creepage.max(xi);
                locked |= xi > lockup_creepage;
                if at {
                    *d += share * dt;
                    locked |= *d > LOCKUP_DWELL_S;
                } else {
                    *d = 0.0;
                }
            }
            if locked {
                lockup = true;
                self.locked_vehicle[v] = true;
            }
        }
        self.max_creepage = max_creepage;
        self.lockup = lockup;
        self.at_limit_s += 0.5 * (any_at_limit as u8 as f64 + self.any_was_at_limit as u8 as f64) * dt;
        self.any_was_at_limit = any_at_limit;
    }

    /// [`Creep::record`] of vehicle v whose axles the observation says roll at one speed with
    /// no creepage, if none is at the limit: their peaks, and nothing at the limit (their zero
    /// creepage leaves the largest as it was). False, with nothing recorded, where one is at
    /// the limit or a zero creepage would count as a slide (the general loop records it).
    fn record_rolling(&mut self, v: usize, o: &Observation) -> bool {
        let axles = &o.normalized_creep[v];
        let k = axles.len();
        let moving = o.axle_speed_mps[v].first().is_some_and(|&s| s > CREEP_STATS_MIN_SPEED_MPS);
        if moving && (axles.iter().any(|&f| f >= ADHESION_LIMIT) || 0.0 > self.lockup_creepage) {
            return false;
        }
        // One loop over the three rows: as separate fills they were calls to memset of four
        // elements each (7 % of a rigid stop).
        let (peaks, was_at_limit, dwell) =
            (&mut self.peak_by_axle[v][..k], &mut self.was_at_limit[v][..k], &mut self.dwell[v][..k]);
        for q in 0..k {
            if moving {
                peaks[q] = peaks[q].max(axles[q]);
            }
            was_at_limit[q] = false;
            dwell[q] = 0.0;
        }
        true
    }
}

/// The state at the last step end (or at the stop).
#[derive(Clone, Copy, Debug)]
pub(super) struct Last {
    pub(super) t: f64,
    pub(super) position_m: f64,
    pub(super) speed_mps: f64,
    /// Mean acceleration (m/s²).
    pub(super) accel_mps2: f64,
    /// Kinetic and elastic energy and the work terms, once a step has ended.
    pub(super) energy: Option<(f64, f64, Option<WorkTerms>)>,
    /// Whether the brakes would hold the train at rest where it is (static holding capacity
    /// against the grade's pull); true on a track that never falls.
    pub(super) holds: bool,
}

/// The trace being sampled: every `interval_s`, the last sample at `last_s`.
pub(super) struct TraceSampler {
    pub(super) interval_s: f64,
    pub(super) last_s: f64,
    pub(super) trace: Trace,
}

/// What the run keeps of its observation at t = 0 (whose storage the observer reuses).
#[derive(Clone, Copy, Debug, Default)]
pub(super) struct First {
    kinetic_energy_j: f64,
    elastic_energy_j: f64,
    controllers: usize,
}

/// Everything the run accumulates step by step.
pub(super) struct Recorder {
    pub(super) creep: Creep,
    pub(super) buff: Vec<Peak>,
    pub(super) draft: Vec<Peak>,
    pub(super) tracking: Vec<Tracking>,
    /// Stopping distance (m) and time (s), once stopped.
    pub(super) stop: Option<(f64, f64)>,
    pub(super) not_stopped: Option<NotStoppedReason>,
    pub(super) last: Last,
    pub(super) trace: Option<TraceSampler>,
    /// What the energy audit and the controller report read of the observation at t = 0.
    pub(super) first: First,
    /// Highest brake-cylinder pressure seen (kPa).
    pub(super) max_cylinder_kpa: f64,
}

impl Recorder {
    pub(super) fn new(s: &Scenario, axles: &[usize], first: &Observation) -> Self {
        let ncp = first.coupler_force_n.len();
        let mut rec = Recorder {
            creep: Creep::new(axles, s.model.lockup_creepage, s.output.distance_only),
            buff: vec![Peak::default(); ncp],
            draft: vec![Peak::default(); ncp],
            tracking: Vec::new(),
            stop: None,
            not_stopped: None,
            last: Last {
                t: 0.0,
                position_m: 0.0,
                speed_mps: s.initial_speed_mps,
                accel_mps2: 0.0,
                energy: None,
                holds: true,
            },
            trace: s.output.trace_interval_s.map(|dt| TraceSampler {
                interval_s: dt,
                last_s: 0.0,
                trace: Trace::default(),
            }),
            first: First {
                kinetic_energy_j: first.kinetic_energy_j,
                elastic_energy_j: first.elastic_energy_j,
                controllers: first.controllers.len(),
            },
            max_cylinder_kpa: 0.0,
        };
        rec.record(first, 0.0, 0.0);
        if let Some(tr) = rec.trace.as_mut() {
            push_sample(&mut tr.trace, 0.0, first);
        }
        rec
    }

    /// Accounts for a step of length dt ending at t with observation o.
    pub(super) fn record(&mut self, o: &Observation, t: f64, dt: f64) {
        self.creep.record(o, dt);
        if t > TRACKING_FROM_S {
            self.record_tracking(o, dt);
        }
        if self.creep.distance_only {
            return;
        }
        self.max_cylinder_kpa = o.cylinder_kpa.iter().copied().fold(self.max_cylinder_kpa, f64::max);
        for (c, &f) in o.coupler_force_n.iter().enumerate() {
            let kn = f / 1000.0;
            self.buff[c].update(-kn, t, o.front_position_m);
            self.draft[c].update(kn, t, o.front_position_m);
        }
    }

    pub(super) fn record_tracking(&mut self, o: &Observation, dt: f64) {
        if self.tracking.len() < o.controllers.len() {
            self.tracking.resize(o.controllers.len(), Tracking::default());
        }
        for (k, c) in o.controllers.iter().enumerate() {
            let tr = &mut self.tracking[k];
            if c.saturated {
                tr.saturated_s += dt;
            } else {
                let e = c.plant_output - c.reference_output;
                tr.error_sq_s += e * e * dt;
                tr.unsaturated_s += dt;
            }
        }
    }
}

impl Recorder {
    /// The prediction from what the run recorded.
    pub(super) fn into_prediction(
        self,
        s: &Scenario,
        measurement: Option<MeasurementKind>,
        stats: Stats,
        method: &str,
        states: usize,
        wall_ms: f64,
    ) -> Prediction {
        let coupler_envelope: Vec<CouplerPeak> = self
            .buff
            .iter()
            .zip(&self.draft)
            .enumerate()
            .map(|(c, (buff, draft))| CouplerPeak {
                coupler: c + 1,
                max_buff_kn: buff.force_kn,
                max_draft_kn: draft.force_kn,
                max_buff_time_s: buff.time_s,
                max_buff_position_m: buff.position_m,
                max_draft_time_s: draft.time_s,
                max_draft_position_m: draft.position_m,
            })
            .collect();
        let max_coupler = coupler_envelope.iter().map(|c| c.max_buff_kn.max(c.max_draft_kn)).fold(0.0, f64::max);
        let energy_audit = self.energy_audit();
        let controller = self.controller_report(s, measurement);
        let creep = self.creep;
        let pneumatic = s.braking.pneumatic.map(|p| PneumaticReport {
            application: p.application.name().to_string(),
            propagation_to_rear_s: p.onset_times_s(&s.vehicles).iter().copied().fold(p.delay_s, f64::max) - p.delay_s,
            max_cylinder_kpa: self.max_cylinder_kpa,
        });
        Prediction {
            stopping_distance_m: self.stop.map(|s| s.0),
            stopping_time_s: self.stop.map(|s| s.1),
            stopped: self.stop.is_some(),
            not_stopped_reason: self.not_stopped,
            distance_travelled_m: self.stop.map(|s| s.0).unwrap_or(self.last.position_m),
            simulated_time_s: self.stop.map(|s| s.1).unwrap_or(self.last.t),
            initial_speed_kmh: mps_to_kmh(s.initial_speed_mps),
            train_mass_t: s.vehicles.iter().map(|v| v.total_mass_kg()).sum::<f64>() / 1000.0,
            max_normalized_creep: creep.peak_by_axle.iter().flatten().copied().fold(0.0, f64::max),
            peak_normalized_creep_by_axle: creep.peak_by_axle.to_rows(),
            wheel_lockup: creep.lockup,
            lockup_vehicles: (0..creep.locked_vehicle.len()).filter(|&v| creep.locked_vehicle[v]).collect(),
            train_length_m: s.train_length_m(),
            pneumatic,
            adhesion_limit_time_s: creep.at_limit_s,
            max_creepage: creep.max_creepage,
            coupler_envelope,
            max_coupler_force_kn: max_coupler,
            coupler_limit_kn: COUPLER_LIMIT_KN,
            coupler_limit_exceeded: max_coupler > COUPLER_LIMIT_KN,
            model_version: crate::engine::MODEL_VERSION.to_string(),
            solver: SolverReport {
                fidelity: match s.fidelity() {
                    Fidelity::Auto => Fidelity::Full,
                    f => f,
                }
                .name()
                .to_string(),
                method: method.to_string(),
                rtol: s.model.rtol,
                steps: stats.steps,
                rejected_steps: stats.rejected_steps,
                rhs_evals: stats.rhs_evals,
                jacobian_evals: stats.jacobian_evals,
                lu_factorizations: stats.lu_factorizations,
                states,
                wall_time_ms: wall_ms,
            },
            trace: self.trace.map(|t| t.trace),
            energy_audit,
            controller,
            distribution: None,
        }
    }

    /// The energy balance from t = 0 to the last step end, when the audit ran.
    pub(super) fn energy_audit(&self) -> Option<EnergyAudit> {
        let (ke1, pe1, work) = self.last.energy?;
        let a = &self.first;
        work.map(|w| {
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
        })
    }

    /// The closed-loop controllers' report, under MRAC or PID; `measurement` is what the
    /// model says its controllers read.
    pub(super) fn controller_report(
        &self,
        s: &Scenario,
        measurement: Option<MeasurementKind>,
    ) -> Option<ControllerReport> {
        let (law, arrangement) = match &s.braking.control {
            Control::Mrac(m) => (ControlLaw::Mrac, m.arrangement),
            Control::Pid(p) => (ControlLaw::Pid, p.arrangement),
            Control::Notch { .. } | Control::TorqueRamp { .. } => return None,
        };
        if self.first.controllers == 0 {
            // No motor to command (`Braking::controls_motors`): no controller ran.
            return None;
        }
        Some(ControllerReport {
            law,
            arrangement,
            measurement: measurement?,
            controllers: self.first.controllers,
            tracking_rms: self.tracking.first().and_then(Tracking::rms),
            worst_tracking_rms: self.tracking.iter().filter_map(Tracking::rms).reduce(f64::max),
            saturated_time_s: self.tracking.first().map(|t| t.saturated_s).unwrap_or(0.0),
        })
    }
}

pub(super) fn push_sample(tr: &mut Trace, t: f64, o: &Observation) {
    tr.time_s.push(t);
    tr.distance_m.push(o.front_position_m);
    tr.speed_kmh.push(mps_to_kmh(o.mean_speed_mps));
    let first_axle = |m: &crate::engine::model::PerAxle| m.first().and_then(|a| a.first()).copied().unwrap_or(0.0);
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
    if !o.cylinder_kpa.is_empty() {
        tr.cylinder_kpa.push(o.cylinder_kpa.clone());
        tr.shoe_force_kn.push(o.shoe_force_n / 1000.0);
    }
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
