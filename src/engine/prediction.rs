//! The answer to a prediction request (api.md "Prediction"). Forces are reported in kN,
//! speeds in km/h, as the contract names them.

use crate::engine::control::{Arrangement, MeasurementKind};
use serde::{Deserialize, Serialize};
use utoipa::ToSchema;

/// Why a run ended without the train stopping.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, ToSchema)]
#[serde(rename_all = "snake_case")]
pub enum NotStoppedReason {
    /// The distance cap (`model.max_distance_m`) was reached while still moving.
    DistanceCap,
    /// The time cap (`model.max_time_s`) was reached while still moving.
    TimeCap,
    /// The train was gaining speed on a falling gradient: the brakes cannot hold it.
    GradientBeyondBrakes,
}

/// Buff and draft peaks of one coupler, as positive magnitudes.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, ToSchema)]
pub struct CouplerPeak {
    /// Coupler number, 1 behind the first vehicle.
    pub coupler: usize,
    /// Largest compression (kN).
    pub max_buff_kn: f64,
    /// Largest tension (kN).
    pub max_draft_kn: f64,
    /// When the largest buff happened (s).
    pub max_buff_time_s: f64,
    /// Where the front of the train was then (m).
    pub max_buff_position_m: f64,
    /// When the largest draft happened (s).
    pub max_draft_time_s: f64,
    /// Where the front of the train was then (m).
    pub max_draft_position_m: f64,
}

/// Work of the integrator.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, ToSchema)]
pub struct SolverReport {
    /// The vehicle model that ran: `full`, `hybrid` or `reduced` (`model.fidelity`, with
    /// `auto` resolved by the train's length).
    pub fidelity: String,
    /// `rosenbrock23` (implicit, default) or `dopri5` (explicit reference).
    pub method: String,
    /// Relative tolerance used.
    pub rtol: f64,
    /// Accepted steps.
    pub steps: usize,
    /// Rejected steps.
    pub rejected_steps: usize,
    /// Right-hand-side evaluations.
    pub rhs_evals: usize,
    /// Jacobian evaluations.
    pub jacobian_evals: usize,
    /// LU factorizations.
    pub lu_factorizations: usize,
    /// States in the model.
    pub states: usize,
    /// Wall time of the simulation (ms). The only field that varies between identical runs.
    pub wall_time_ms: f64,
}

/// Time series sampled at the requested interval.
#[derive(Clone, Debug, PartialEq, Default, Serialize, Deserialize, ToSchema)]
pub struct Trace {
    /// Time since the brake request (s).
    pub time_s: Vec<f64>,
    /// Distance travelled by the front of the train (m).
    pub distance_m: Vec<f64>,
    /// Mean train speed (km/h).
    pub speed_kmh: Vec<f64>,
    /// Braking torque, dynamic plus air, on the first locomotive's first axle (N·m).
    pub braking_torque_nm: Vec<f64>,
    /// DC motor current of that axle (A); empty for AC.
    pub motor_current_a: Vec<f64>,
    /// AC excitation frequency of that axle (Hz); empty for DC.
    pub excitation_frequency_hz: Vec<f64>,
    /// Normalized creep force F_cr/(μN) of the first axle.
    pub normalized_creep: Vec<f64>,
    /// Largest normalized creep force over all axles.
    pub max_normalized_creep: Vec<f64>,
    /// μ under the first axle.
    pub mu: Vec<f64>,
    /// Coupler forces per sample, front to back (kN; negative buff, positive draft).
    pub coupler_force_kn: Vec<Vec<f64>>,
    /// Creepage of the first axle (-).
    pub creepage: Vec<f64>,
    /// Normal load of the first axle, both wheels (kN).
    pub normal_load_kn: Vec<f64>,
    /// MRAC reference-model output y_m of the first controller; empty without MRAC.
    pub reference_output: Vec<f64>,
    /// MRAC reference input r = u_c(v) × application envelope; empty without MRAC.
    pub reference_input: Vec<f64>,
    /// MRAC command u ∈ [0, 1] of the first controller; empty without MRAC.
    pub command: Vec<f64>,
    /// MRAC feedforward gain φ₁; empty without MRAC.
    pub phi1: Vec<f64>,
    /// MRAC feedback gain φ₂; empty without MRAC.
    pub phi2: Vec<f64>,
    /// y_p as the first controller reads it (equal to `normalized_creep` with ideal
    /// measurement); empty without a controller.
    pub measured_output: Vec<f64>,
    /// The first controller's estimate of N/S_T (1/m); empty unless it estimates S_T.
    pub n_over_s_t_per_m: Vec<f64>,
    /// Brake-cylinder pressure per sample, vehicle by vehicle, front first (kPa); absent
    /// without the pneumatic brake.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub cylinder_kpa: Vec<Vec<f64>>,
    /// Retarding force of every brake shoe of the train at the treads (kN); absent without the
    /// pneumatic brake.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub shoe_force_kn: Vec<f64>,
}

impl Trace {
    /// Every scalar series, for whoever needs to walk them all (the service's cache weighs
    /// entries by their size). Keep in step with the fields above.
    pub fn scalar_series(&self) -> [&[f64]; 19] {
        [
            &self.time_s,
            &self.distance_m,
            &self.speed_kmh,
            &self.braking_torque_nm,
            &self.motor_current_a,
            &self.excitation_frequency_hz,
            &self.normalized_creep,
            &self.max_normalized_creep,
            &self.mu,
            &self.creepage,
            &self.normal_load_kn,
            &self.reference_output,
            &self.reference_input,
            &self.command,
            &self.phi1,
            &self.phi2,
            &self.measured_output,
            &self.n_over_s_t_per_m,
            &self.shoe_force_kn,
        ]
    }
}

/// A closed-loop control law.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize, ToSchema)]
#[serde(rename_all = "snake_case")]
pub enum ControlLaw {
    /// Model Reference Adaptive Control (chapter 5).
    Mrac,
    /// The PID baseline.
    Pid,
}

/// How the closed-loop controllers did.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, ToSchema)]
pub struct ControllerReport {
    /// The law.
    pub law: ControlLaw,
    /// Which axles each controller measures and drives.
    pub arrangement: Arrangement,
    /// How the controllers read y_p, as the model ran them (the reduced model and the PID
    /// have no estimator states, so they read `estimated` as `calibrated`).
    pub measurement: MeasurementKind,
    /// Controllers in the consist.
    pub controllers: usize,
    /// RMS of y_p − y_m (PID: y_p − r) of the first controller after t = 10 s where its
    /// command is not saturated (-); null when it was saturated all that time (or the stop
    /// ended before 10 s), so there is nothing to judge.
    pub tracking_rms: Option<f64>,
    /// The largest such RMS over all controllers (-); null as above.
    pub worst_tracking_rms: Option<f64>,
    /// Time the first controller's command spent saturated after t = 10 s (s).
    pub saturated_time_s: f64,
}

/// Energy audit over the run (J), when requested.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize, ToSchema)]
pub struct EnergyAudit {
    /// Kinetic energy lost, translation and spin (J).
    pub kinetic_lost_j: f64,
    /// Elastic energy gained by springs and couplers (J).
    pub elastic_gained_j: f64,
    /// Work of dynamic and air brakes (J).
    pub brakes_j: f64,
    /// Work of resistance, drag, grade and curves (J).
    pub resistance_j: f64,
    /// Creep dissipation (J).
    pub creep_j: f64,
    /// Damper dissipation (J).
    pub dampers_j: f64,
    /// (kinetic lost − elastic gained − work) / kinetic lost (-).
    pub relative_imbalance: f64,
}

/// What the automatic air brake did (airbrake.md).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, ToSchema)]
pub struct PneumaticReport {
    /// `minimum_service`, `service`, `full_service` or `emergency`.
    pub application: String,
    /// Latest onset along the train minus t_0 (s): the rear vehicle's with head-end venting,
    /// the middle's with distributed power, 0 with ECP.
    pub propagation_to_rear_s: f64,
    /// Highest brake-cylinder pressure any vehicle reached (kPa).
    pub max_cylinder_kpa: f64,
}

/// Stopping distance, time and the coupler-force envelope of one braking run.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, ToSchema)]
pub struct Prediction {
    /// Distance from the brake request to standstill, front of the train (m); null if it did
    /// not stop.
    pub stopping_distance_m: Option<f64>,
    /// Time from the brake request to standstill (s); null if it did not stop.
    pub stopping_time_s: Option<f64>,
    /// Whether the train stopped.
    pub stopped: bool,
    /// Why not, when it did not.
    pub not_stopped_reason: Option<NotStoppedReason>,
    /// Distance the front travelled in the simulated time (m).
    pub distance_travelled_m: f64,
    /// Simulated time (s).
    pub simulated_time_s: f64,
    /// Initial speed simulated (km/h).
    pub initial_speed_kmh: f64,
    /// Mass of the consist (t): every vehicle's carbody, bogies and wheelsets.
    pub train_mass_t: f64,
    /// Largest F_cr/(μN) over every axle and time.
    pub max_normalized_creep: f64,
    /// Each axle's peak F_cr/(μN), vehicle by vehicle, front first.
    pub peak_normalized_creep_by_axle: Vec<Vec<f64>>,
    /// A wheel slid: creepage above `model.lockup_creepage` or 0.25 s at the adhesion limit.
    pub wheel_lockup: bool,
    /// Vehicles (0-based, front first) with a wheel that slid; empty when none did.
    #[serde(default)]
    pub lockup_vehicles: Vec<usize>,
    /// Length of the train over couplers (m).
    #[serde(default)]
    pub train_length_m: f64,
    /// The automatic air brake's application, propagation and peak cylinder pressure; null
    /// without it.
    #[serde(default)]
    pub pneumatic: Option<PneumaticReport>,
    /// Total time any axle spent at the adhesion limit (s).
    pub adhesion_limit_time_s: f64,
    /// Largest creepage of any axle.
    pub max_creepage: f64,
    /// Buff and draft peaks per coupler.
    pub coupler_envelope: Vec<CouplerPeak>,
    /// Largest coupler force magnitude (kN).
    pub max_coupler_force_kn: f64,
    /// Coupler force limit (kN): 1,100 (ch. 5.3.3).
    pub coupler_limit_kn: f64,
    /// Whether any coupler exceeded it.
    pub coupler_limit_exceeded: bool,
    /// Model and numerics version.
    pub model_version: String,
    /// Integrator statistics.
    pub solver: SolverReport,
    /// Sampled time series, when asked for.
    pub trace: Option<Trace>,
    /// Energy audit, when asked for.
    #[serde(skip_serializing_if = "Option::is_none", default)]
    pub energy_audit: Option<EnergyAudit>,
    /// Closed-loop control performance, under MRAC or PID where the dynamic brake is credited;
    /// null otherwise (no controller runs without a motor to command).
    pub controller: Option<ControllerReport>,
    /// The stopping distance under the request's `uncertainty` (ptc.md), when it has one; the
    /// rest of the Prediction is the nominal run.
    #[serde(skip_serializing_if = "Option::is_none", default)]
    pub distribution: Option<crate::engine::ptc::Distribution>,
}
