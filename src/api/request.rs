//! `PredictRequest`: what clients send. Every struct rejects unknown fields, so a typo is an
//! error rather than a silent default. [`PredictRequest::into_scenario`] turns it into the
//! engine's validated [`Scenario`], naming the field and the bound on any violation.

use crate::engine::adhesion::{Adhesion, Interpolation, Table};
use crate::engine::brakes::{AcMotor, AirBrake, Application, DcMotor, MotorKind};
use crate::engine::contact::ContactGeometry;
use crate::engine::control::{Arrangement, DesiredOutput, Measurement, MracParams, PidParams, SlopeEstimator};
use crate::engine::coupler::{CouplerLaw, CouplerParams};
use crate::engine::disturbance::{Disturbance, Target};
use crate::engine::resistance::ResistanceForm;
use crate::engine::scenario::{Braking, Control, Fidelity, ModelOptions, OutputOptions, Scenario, SolverKind};
use crate::engine::track::{Curve, Track};
use crate::engine::vehicle::{VehicleKind, VehicleParams};
use serde::{Deserialize, Serialize};
use utoipa::ToSchema;

/// Upper bound on the initial speed (km/h).
pub const MAX_SPEED_KMH: f64 = 250.0;
/// Lower bound on the initial speed (km/h): slower, the stop is a matter of centimetres and
/// the run would spend its budget in the creep dynamics near standstill.
pub const MIN_SPEED_KMH: f64 = 1.0;
/// Lower bound on any adhesion coefficient (-): below it no rail is braked on, and a subnormal
/// μ only produced non-finite creep forces.
pub const MIN_MU: f64 = 0.01;

/// A request that makes no physical sense: which field, and what bound it broke.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{field}: {message}")]
pub struct RequestError {
    /// Dotted path of the offending field, e.g. `consist[1].vehicle.carbody_mass_kg`.
    pub field: String,
    /// What is wrong and the bound.
    pub message: String,
}

fn err(field: impl Into<String>, message: impl Into<String>) -> RequestError {
    RequestError { field: field.into(), message: message.into() }
}

/// A number as a client wrote it, compactly: exponent form when very small or very large.
fn num(v: f64) -> String {
    if v != 0.0 && (v.abs() < 1e-4 || v.abs() >= 1e9) {
        format!("{v:e}")
    } else {
        format!("{v}")
    }
}

/// Checks a number is finite and within [lo, hi].
fn bounded(field: &str, v: f64, lo: f64, hi: f64) -> Result<f64, RequestError> {
    if !v.is_finite() {
        return Err(err(field, "must be a finite number"));
    }
    if v < lo || v > hi {
        return Err(err(field, format!("must be between {} and {}, got {}", num(lo), num(hi), num(v))));
    }
    Ok(v)
}

/// Checks a number is finite and > 0 (and ≤ hi).
fn positive(field: &str, v: f64, hi: f64) -> Result<f64, RequestError> {
    if !v.is_finite() {
        return Err(err(field, "must be a finite number"));
    }
    if v <= 0.0 || v > hi {
        return Err(err(field, format!("must be greater than 0 and at most {}, got {}", num(hi), num(v))));
    }
    Ok(v)
}

/// Vehicle presets from Table 4.1.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize, ToSchema)]
#[serde(rename_all = "snake_case")]
pub enum Preset {
    /// Six-axle SD90MAC locomotive, 190.5 t carbody.
    LocomotiveSd90mac,
    /// Four-axle loaded freight car, 130 t carbody.
    WagonLoaded,
    /// Four-axle empty freight car, 27 t carbody.
    WagonEmpty,
}

impl Preset {
    fn params(self) -> VehicleParams {
        match self {
            Preset::LocomotiveSd90mac => VehicleParams::locomotive_sd90mac(),
            Preset::WagonLoaded => VehicleParams::wagon_loaded(),
            Preset::WagonEmpty => VehicleParams::wagon_empty(),
        }
    }
}

/// Vehicle kind of an explicit vehicle.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize, ToSchema)]
#[serde(rename_all = "snake_case")]
pub enum Kind {
    /// Brakes dynamically on every axle.
    Locomotive,
    /// Air brake only.
    Wagon,
}

/// An explicit vehicle: a kind (and optionally a preset to start from) with any Table 4.1
/// value overridden. Unset fields take the preset's value (default: `locomotive_sd90mac` for
/// locomotives, `wagon_loaded` for wagons).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct VehicleSpec {
    /// Locomotive or wagon.
    pub kind: Option<Kind>,
    /// Preset to start from.
    pub base: Option<Preset>,
    /// Carbody mass (kg), 1,000–400,000.
    #[schema(minimum = 1000, maximum = 400000)]
    pub carbody_mass_kg: Option<f64>,
    /// Carbody pitch inertia (kg·m²).
    pub carbody_pitch_inertia_kgm2: Option<f64>,
    /// Axles: 2, 4, 6 or 8 (two bogies).
    pub axles: Option<u32>,
    /// Bogie mass (kg).
    pub bogie_mass_kg: Option<f64>,
    /// Bogie pitch inertia (kg·m²).
    pub bogie_pitch_inertia_kgm2: Option<f64>,
    /// Wheelset mass (kg).
    pub wheelset_mass_kg: Option<f64>,
    /// Wheelset spin inertia (kg·m²).
    pub wheelset_inertia_kgm2: Option<f64>,
    /// Wheel radius (m), 0.3–0.7.
    #[schema(minimum = 0.3, maximum = 0.7)]
    pub wheel_radius_m: Option<f64>,
    /// Primary stiffness x per side (N/m).
    pub primary_stiffness_x_n_per_m: Option<f64>,
    /// Primary damping x per side (N·s/m).
    pub primary_damping_x_ns_per_m: Option<f64>,
    /// Primary stiffness z per side (N/m).
    pub primary_stiffness_z_n_per_m: Option<f64>,
    /// Primary damping z per side (N·s/m).
    pub primary_damping_z_ns_per_m: Option<f64>,
    /// Secondary stiffness x per side (N/m).
    pub secondary_stiffness_x_n_per_m: Option<f64>,
    /// Secondary damping x per side (N·s/m).
    pub secondary_damping_x_ns_per_m: Option<f64>,
    /// Secondary stiffness z per side (N/m).
    pub secondary_stiffness_z_n_per_m: Option<f64>,
    /// Secondary damping z per side (N·s/m).
    pub secondary_damping_z_ns_per_m: Option<f64>,
    /// l_1, carbody centre to bogie centre (m).
    pub bogie_half_spacing_m: Option<f64>,
    /// l_2, bogie centre to outer axle (m).
    pub axle_spacing_m: Option<f64>,
    /// h_1 (m).
    pub secondary_height_m: Option<f64>,
    /// h_2 (m).
    pub bogie_secondary_height_m: Option<f64>,
    /// h_3 (m).
    pub primary_height_m: Option<f64>,
    /// h_4 (m).
    pub coupler_height_m: Option<f64>,
    /// Davis C (-).
    pub drag_coefficient: Option<f64>,
    /// Frontal area (m²).
    pub frontal_area_m2: Option<f64>,
    /// Length over couplers (m).
    pub length_m: Option<f64>,
}

/// One consist entry: `{"preset": NAME, "count": N}` or `{"vehicle": {...}}`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct ConsistEntry {
    /// A preset vehicle.
    pub preset: Option<Preset>,
    /// How many of the preset (default 1), 1–10,000.
    #[schema(minimum = 1, maximum = 10000)]
    pub count: Option<u32>,
    /// An explicit vehicle.
    pub vehicle: Option<VehicleSpec>,
}

/// Table interpolation.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize, ToSchema)]
#[serde(rename_all = "snake_case")]
pub enum InterpolationSpec {
    /// Linear between rows.
    Linear,
    /// Each row holds until the next.
    Step,
}

/// Curtius–Kniffler parameters.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct CurtiusKnifflerSpec {
    /// Rail-condition factor, (0, 1.5].
    #[schema(exclusive_minimum = 0, maximum = 1.5)]
    pub factor: f64,
}

/// Adhesion μ: exactly one of the forms; tables take `interpolation` (default linear).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct AdhesionSpec {
    /// Constant μ, 0.01–1 (below 0.01 no rail is braked on; tiny values would only
    /// exercise floating point).
    #[schema(minimum = 0.01, maximum = 1)]
    pub constant: Option<f64>,
    /// Rows [t (s), μ].
    pub by_time_s: Option<Vec<[f64; 2]>>,
    /// Rows [position (m), μ].
    pub by_distance_m: Option<Vec<[f64; 2]>>,
    /// Rows [speed (km/h), μ].
    pub by_speed_kmh: Option<Vec<[f64; 2]>>,
    /// The Curtius–Kniffler curve.
    pub curtius_kniffler: Option<CurtiusKnifflerSpec>,
    /// Table interpolation.
    pub interpolation: Option<InterpolationSpec>,
}

/// Motor type.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize, ToSchema)]
#[serde(rename_all = "snake_case")]
pub enum MotorSpec {
    /// DC motors, current controlled.
    Dc,
    /// AC induction motors, excitation-frequency controlled.
    Ac,
}

/// Which axles one MRAC controller measures and drives.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize, ToSchema)]
#[serde(rename_all = "snake_case")]
pub enum ArrangementSpec {
    /// Each locomotive axle its own controller (default).
    PerAxle,
    /// One controller per locomotive on the first wheelset drives every axle (ch. 5.3.3).
    FirstAxle,
}

/// How an MRAC controller measures its plant output y_p.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize, ToSchema)]
#[serde(rename_all = "snake_case")]
pub enum MeasurementSpec {
    /// Default. The dissertation's reading: N/S_T through the calibration curve, with S_T the
    /// axle's own torque/creep slope at its operating point (what the online estimate converges
    /// to). Carries the curve's load error at the ideal measurement's cost.
    Calibrated,
    /// The same curve with S_T estimated online from creep torque and creepage, transients
    /// included. MRAC at full fidelity only (elsewhere it reads as `calibrated`); 40–190 times
    /// the solver steps.
    Estimated,
    /// The true F_cr/(μN) of the axle (no locomotive can measure it, it needs μ).
    Ideal,
}

impl From<MeasurementSpec> for Measurement {
    fn from(m: MeasurementSpec) -> Self {
        match m {
            MeasurementSpec::Calibrated => Measurement::Calibrated,
            MeasurementSpec::Ideal => Measurement::Ideal,
            MeasurementSpec::Estimated => Measurement::Estimated(SlopeEstimator::default()),
        }
    }
}

impl From<ArrangementSpec> for Arrangement {
    fn from(a: ArrangementSpec) -> Self {
        match a {
            ArrangementSpec::PerAxle => Arrangement::PerAxle,
            ArrangementSpec::FirstAxle => Arrangement::FirstAxle,
        }
    }
}

/// MRAC gains and design (chapter 5). Every field optional with the dissertation's default.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct MracSpec {
    /// Adaptation gain γ, 0–10,000. Default 500.
    #[schema(minimum = 0, maximum = 10000)]
    pub gamma: Option<f64>,
    /// Reference-model natural frequency (rad/s), 0.1–50. Default 5.
    #[schema(minimum = 0.1, maximum = 50)]
    pub omega_n_rad_s: Option<f64>,
    /// Reference-model damping ratio, 0.1–2. Default 0.7.
    #[schema(minimum = 0.1, maximum = 2)]
    pub zeta: Option<f64>,
    /// `per_axle` (default) or `first_axle`.
    pub arrangement: Option<ArrangementSpec>,
    /// Desired normalized creep force at low speed, (0, 1). Default 0.75.
    #[schema(exclusive_minimum = 0, exclusive_maximum = 1)]
    pub desired_at_low_speed: Option<f64>,
    /// Desired normalized creep force at high speed, (0, 1). Default 0.55.
    #[schema(exclusive_minimum = 0, exclusive_maximum = 1)]
    pub desired_at_high_speed: Option<f64>,
    /// Speed up to which the low-speed value holds (km/h). Default 40.
    #[schema(minimum = 0, maximum = 250)]
    pub desired_low_speed_kmh: Option<f64>,
    /// Speed from which the high-speed value holds (km/h). Default 90.
    #[schema(minimum = 0, maximum = 300)]
    pub desired_high_speed_kmh: Option<f64>,
    /// Initial feedforward gain φ₁, −10–10. Default 1 (the first command is u_c itself).
    #[schema(minimum = -10, maximum = 10)]
    pub initial_phi1: Option<f64>,
    /// `calibrated` (default), `estimated` or `ideal`: how the controller measures y_p. The
    /// reduced model has no estimator states: it reads `estimated` as `calibrated`, at the
    /// static axle loads.
    pub measurement: Option<MeasurementSpec>,
    /// Initial feedback gain φ₂, −10–10. Default 1 (negative feedback from the start, so the
    /// command falls the moment creep saturates).
    #[schema(minimum = -10, maximum = 10)]
    pub initial_phi2: Option<f64>,
}

impl MracSpec {
    fn into_params(self) -> Result<MracParams, RequestError> {
        let d = MracParams::default();
        let dd = d.desired;
        let desired = DesiredOutput {
            at_low: bounded(
                "braking.control.mrac.desired_at_low_speed",
                self.desired_at_low_speed.unwrap_or(dd.at_low),
                0.01,
                0.99,
            )?,
            at_high: bounded(
                "braking.control.mrac.desired_at_high_speed",
                self.desired_at_high_speed.unwrap_or(dd.at_high),
                0.01,
                0.99,
            )?,
            low_kmh: bounded(
                "braking.control.mrac.desired_low_speed_kmh",
                self.desired_low_speed_kmh.unwrap_or(dd.low_kmh),
                0.0,
                250.0,
            )?,
            high_kmh: bounded(
                "braking.control.mrac.desired_high_speed_kmh",
                self.desired_high_speed_kmh.unwrap_or(dd.high_kmh),
                0.0,
                300.0,
            )?,
        };
        if desired.high_kmh <= desired.low_kmh {
            return Err(err(
                "braking.control.mrac.desired_high_speed_kmh",
                format!("must exceed desired_low_speed_kmh ({}), got {}", desired.low_kmh, desired.high_kmh),
            ));
        }
        Ok(MracParams {
            gamma: bounded("braking.control.mrac.gamma", self.gamma.unwrap_or(d.gamma), 0.0, 10_000.0)?,
            omega_n_rad_s: bounded(
                "braking.control.mrac.omega_n_rad_s",
                self.omega_n_rad_s.unwrap_or(d.omega_n_rad_s),
                0.1,
                50.0,
            )?,
            zeta: bounded("braking.control.mrac.zeta", self.zeta.unwrap_or(d.zeta), 0.1, 2.0)?,
            arrangement: self.arrangement.unwrap_or(ArrangementSpec::PerAxle).into(),
            measurement: self.measurement.unwrap_or(MeasurementSpec::Calibrated).into(),
            desired,
            initial_phi1: bounded(
                "braking.control.mrac.initial_phi1",
                self.initial_phi1.unwrap_or(d.initial_phi1),
                -10.0,
                10.0,
            )?,
            initial_phi2: bounded(
                "braking.control.mrac.initial_phi2",
                self.initial_phi2.unwrap_or(d.initial_phi2),
                -10.0,
                10.0,
            )?,
            ..d
        })
    }
}

/// PID gains (the baseline), on the same output and target as the MRAC.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct PidSpec {
    /// Proportional gain, 0–100. Default 2.
    #[schema(minimum = 0, maximum = 100)]
    pub kp: Option<f64>,
    /// Integral gain (1/s), 0–10,000. Default 60.
    #[schema(minimum = 0, maximum = 10000)]
    pub ki: Option<f64>,
    /// Derivative gain (s), 0–10. Default 0.
    #[schema(minimum = 0, maximum = 10)]
    pub kd: Option<f64>,
    /// Derivative filter time constant (s), 0.001–1. Default 0.02.
    #[schema(minimum = 0.001, maximum = 1)]
    pub derivative_filter_s: Option<f64>,
    /// `per_axle` (default) or `first_axle`.
    pub arrangement: Option<ArrangementSpec>,
    /// `calibrated` (default) or `ideal`: the same measured output as the MRAC's.
    pub measurement: Option<MeasurementSpec>,
}

impl PidSpec {
    fn into_params(self) -> Result<PidParams, RequestError> {
        let d = PidParams::default();
        Ok(PidParams {
            kp: bounded("braking.control.pid.kp", self.kp.unwrap_or(d.kp), 0.0, 100.0)?,
            ki: bounded("braking.control.pid.ki", self.ki.unwrap_or(d.ki), 0.0, 10_000.0)?,
            kd: bounded("braking.control.pid.kd", self.kd.unwrap_or(d.kd), 0.0, 10.0)?,
            derivative_filter_s: bounded(
                "braking.control.pid.derivative_filter_s",
                self.derivative_filter_s.unwrap_or(d.derivative_filter_s),
                0.001,
                1.0,
            )?,
            arrangement: self.arrangement.unwrap_or(ArrangementSpec::PerAxle).into(),
            measurement: match self.measurement.unwrap_or(MeasurementSpec::Calibrated) {
                MeasurementSpec::Estimated => {
                    return Err(err(
                        "braking.control.pid.measurement",
                        "the PID reads `calibrated` or `ideal`; `estimated` (online S_T) is an MRAC option",
                    ))
                }
                m => m.into(),
            },
            ..d
        })
    }
}

/// Dynamic-brake control: exactly one of `mrac`, `notch`, `pid`. Default MRAC.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct ControlSpec {
    /// Model Reference Adaptive Control (chapter 5), the default.
    pub mrac: Option<MracSpec>,
    /// Fixed position 1, 2 or 3 (chapter 4).
    #[schema(minimum = 1, maximum = 3)]
    pub notch: Option<u8>,
    /// PID baseline.
    pub pid: Option<PidSpec>,
}

/// Air-brake schedule.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct AirBrakeSpec {
    /// Speed below which it applies (km/h). Default 15.
    pub on_below_kmh: Option<f64>,
    /// Speed at which it is full (km/h). Default 5.
    pub full_at_kmh: Option<f64>,
    /// Full torque per wheelset (N·m), 0–50,000. Default 5,000.
    #[schema(minimum = 0, maximum = 50000)]
    pub torque_nm: Option<f64>,
}

fn some_null<'de, D: serde::Deserializer<'de>, T: Deserialize<'de>>(d: D) -> Result<Option<Option<T>>, D::Error> {
    Option::<T>::deserialize(d).map(Some)
}

/// Brakes.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct BrakingSpec {
    /// `dc` or `ac` (default `ac`: the SD90MAC is an AC locomotive).
    pub motor: Option<MotorSpec>,
    /// Control; default MRAC.
    pub control: Option<ControlSpec>,
    /// Delay before the dynamic brake starts (s), 0–60. Default 1.
    #[schema(minimum = 0, maximum = 60)]
    pub application_delay_s: Option<f64>,
    /// Rise time to full command (s), 0–60. Default 4.
    #[schema(minimum = 0, maximum = 60)]
    pub application_ramp_s: Option<f64>,
    /// Air brake; `null` turns it off. Absent: on (15 → 5 km/h, 5,000 N·m) with DC motors, off
    /// with AC motors (the seed's AC runs brake dynamically to standstill).
    #[serde(default, deserialize_with = "some_null", skip_serializing_if = "Option::is_none")]
    #[schema(value_type = Option<AirBrakeSpec>)]
    pub air_brake: Option<Option<AirBrakeSpec>>,
}

/// A curved stretch.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct CurveSpec {
    /// Start (m).
    pub from_m: f64,
    /// End (m).
    pub to_m: f64,
    /// Radius (m), ≥ 50.
    #[schema(minimum = 50)]
    pub radius_m: f64,
}

/// Track profile.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct TrackSpec {
    /// Rows [position (m), gradient (‰, positive uphill)], piecewise linear; |gradient| ≤ 60.
    pub gradient_permille: Option<Vec<[f64; 2]>>,
    /// Curves.
    pub curves: Option<Vec<CurveSpec>>,
}

/// Slack coupler parameters.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct SlackSpec {
    /// Dead band (m), 0–0.2. Default 0.03.
    #[schema(minimum = 0, maximum = 0.2)]
    pub slack_m: Option<f64>,
}

/// Empty parameter object.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct Empty {}

/// Coupler law: exactly one of `linear`, `slack`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct CouplerSpec {
    /// Linear spring-damper (eq 3.8).
    pub linear: Option<Empty>,
    /// With slack (eq 3.7).
    pub slack: Option<SlackSpec>,
    /// Stiffness override (N/m).
    pub stiffness_n_per_m: Option<f64>,
    /// Damping override (N·s/m).
    pub damping_ns_per_m: Option<f64>,
}

/// Vehicle model.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize, ToSchema)]
#[serde(rename_all = "snake_case")]
pub enum FidelitySpec {
    /// Multibody chapter-3 model.
    Full,
    /// One degree of freedom per vehicle.
    Reduced,
}

/// Davis form.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize, ToSchema)]
#[serde(rename_all = "snake_case")]
pub enum ResistanceSpec {
    /// Correct SI form (default).
    Arema,
    /// The dissertation's form.
    Seed,
}

/// Integrator.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize, ToSchema)]
#[serde(rename_all = "snake_case")]
pub enum SolverSpec {
    /// Implicit Rosenbrock (default).
    Implicit,
    /// Explicit Dormand–Prince, steps ≤ 1 ms.
    ExplicitReference,
}

/// What a robustness disturbance scales (chapter 6).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize, ToSchema)]
#[serde(rename_all = "snake_case")]
pub enum DisturbanceTargetSpec {
    /// Coupler stiffness and damping together.
    CouplerStiffnessAndDamping,
    /// Primary suspension stiffness and damping.
    PrimarySuspension,
    /// The creepage the wheel–rail contact sees.
    LongitudinalCreepage,
    /// The normal load the wheel–rail contact sees.
    NormalLoad,
    /// The dynamic-brake torque delivered.
    BrakingTorque,
}

/// A square-wave disturbance: factor 1 + amplitude until the first switch time, then the sign
/// alternates at each switch.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct DisturbanceSpec {
    /// What it scales.
    pub target: DisturbanceTargetSpec,
    /// Relative amplitude, 0–0.9 (chapter 6: 0.25 or 0.2).
    #[schema(minimum = 0, maximum = 0.9)]
    pub amplitude: f64,
    /// Switch times (s), strictly increasing, 0–10,000 (chapter 6: 15, 30, 45, 60).
    pub switch_times_s: Vec<f64>,
}

/// Model options.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct ModelSpec {
    /// `full` (default) or `reduced`.
    pub fidelity: Option<FidelitySpec>,
    /// Coupler law.
    pub coupler: Option<CouplerSpec>,
    /// `arema` (default) or `seed`.
    pub resistance: Option<ResistanceSpec>,
    /// Aerodynamic drag on (default true).
    pub aero_drag: Option<bool>,
    /// `implicit` (default) or `explicit_reference`.
    pub solver: Option<SolverSpec>,
    /// Relative tolerance, 1e-10–1e-2. Default 1e-6.
    #[schema(minimum = 1e-10, maximum = 1e-2)]
    pub rtol: Option<f64>,
    /// Creepage counted as a slide, 0.005–0.5. Default 0.05.
    #[schema(minimum = 0.005, maximum = 0.5)]
    pub lockup_creepage: Option<f64>,
    /// Low-speed threshold (m/s), 0.001–0.1. Default 0.01.
    #[schema(minimum = 0.001, maximum = 0.1)]
    pub low_speed_mps: Option<f64>,
    /// Distance cap (m), 100–100,000. Default 30,000.
    #[schema(minimum = 100, maximum = 100000)]
    pub max_distance_m: Option<f64>,
    /// Time cap (s), 10–7,200. Default 1,800.
    #[schema(minimum = 10, maximum = 7200)]
    pub max_time_s: Option<f64>,
    /// Integrate an energy audit (default false).
    pub energy_audit: Option<bool>,
    /// Square-wave plant disturbances for robustness studies (default none).
    pub disturbances: Option<Vec<DisturbanceSpec>>,
}

/// Output options.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct OutputSpec {
    /// Include a trace (default false).
    pub trace: Option<bool>,
    /// Trace sample interval (s), 0.01–60. Default 0.5.
    #[schema(minimum = 0.01, maximum = 60)]
    pub trace_interval_s: Option<f64>,
}

/// A braking question: consist, speed, adhesion, and optionally brakes, track and model.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct PredictRequest {
    /// Vehicles front first.
    pub consist: Vec<ConsistEntry>,
    /// Speed at the brake request (km/h), 1–250.
    #[schema(minimum = 1, maximum = 250)]
    pub initial_speed_kmh: f64,
    /// Adhesion estimate.
    pub adhesion: AdhesionSpec,
    /// Brakes.
    pub braking: Option<BrakingSpec>,
    /// Track profile.
    pub track: Option<TrackSpec>,
    /// Model options.
    pub model: Option<ModelSpec>,
    /// Output options.
    pub output: Option<OutputSpec>,
}

/// Limits a service or CLI imposes on requests.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Limits {
    /// Most vehicles in one consist.
    pub max_vehicles: usize,
    /// Most locomotives in one consist (each carries six axle controllers).
    pub max_locomotives: usize,
    /// Most trace samples.
    pub max_trace_points: usize,
    /// Most rows in any table.
    pub max_table_rows: usize,
}

impl Default for Limits {
    fn default() -> Self {
        Self { max_vehicles: 400, max_locomotives: 24, max_trace_points: 100_000, max_table_rows: 10_000 }
    }
}

fn table(
    field: &str,
    rows: &[[f64; 2]],
    interp: Interpolation,
    limits: &Limits,
    x_lo: f64,
    x_hi: f64,
) -> Result<Table, RequestError> {
    if rows.is_empty() {
        return Err(err(field, "needs at least one row"));
    }
    if rows.len() > limits.max_table_rows {
        return Err(err(field, format!("at most {} rows, got {}", limits.max_table_rows, rows.len())));
    }
    let mut out = Vec::with_capacity(rows.len());
    for (i, r) in rows.iter().enumerate() {
        let x = bounded(&format!("{field}[{i}][0]"), r[0], x_lo, x_hi)?;
        let mu = bounded(&format!("{field}[{i}][1]"), r[1], MIN_MU, 1.0)?;
        if let Some(&(px, _)) = out.last() {
            if x <= px {
                return Err(err(format!("{field}[{i}][0]"), format!("must be strictly increasing, {x} follows {px}")));
            }
        }
        out.push((x, mu));
    }
    Ok(Table { rows: out, interpolation: interp })
}

fn disturbances(specs: Vec<DisturbanceSpec>, limits: &Limits) -> Result<Vec<Disturbance>, RequestError> {
    if specs.len() > 16 {
        return Err(err("model.disturbances", format!("at most 16, got {}", specs.len())));
    }
    specs
        .into_iter()
        .enumerate()
        .map(|(i, d)| {
            let path = format!("model.disturbances[{i}]");
            let amplitude = bounded(&format!("{path}.amplitude"), d.amplitude, 0.0, 0.9)?;
            if d.switch_times_s.len() > limits.max_table_rows {
                return Err(err(format!("{path}.switch_times_s"), format!("at most {} times", limits.max_table_rows)));
            }
            let mut last = f64::NEG_INFINITY;
            for (k, &t) in d.switch_times_s.iter().enumerate() {
                let t = bounded(&format!("{path}.switch_times_s[{k}]"), t, 0.0, 1e4)?;
                if t <= last {
                    return Err(err(
                        format!("{path}.switch_times_s[{k}]"),
                        format!("must be strictly increasing, {t} follows {last}"),
                    ));
                }
                last = t;
            }
            let target = match d.target {
                DisturbanceTargetSpec::CouplerStiffnessAndDamping => Target::CouplerStiffnessAndDamping,
                DisturbanceTargetSpec::PrimarySuspension => Target::PrimarySuspension,
                DisturbanceTargetSpec::LongitudinalCreepage => Target::LongitudinalCreepage,
                DisturbanceTargetSpec::NormalLoad => Target::NormalLoad,
                DisturbanceTargetSpec::BrakingTorque => Target::BrakingTorque,
            };
            Ok(Disturbance { target, amplitude, switch_times_s: d.switch_times_s })
        })
        .collect()
}

macro_rules! override_field {
    ($v:ident, $spec:ident, $path:expr, $( $name:ident : $lo:expr, $hi:expr );* $(;)?) => {
        $( if let Some(x) = $spec.$name {
            $v.$name = bounded(&format!("{}.{}", $path, stringify!($name)), x, $lo, $hi)?;
        } )*
    };
}

impl VehicleSpec {
    fn into_params(self, path: &str) -> Result<VehicleParams, RequestError> {
        let kind = self.kind.or(match self.base {
            Some(Preset::LocomotiveSd90mac) => Some(Kind::Locomotive),
            Some(_) => Some(Kind::Wagon),
            None => None,
        });
        let kind = kind.ok_or_else(|| err(format!("{path}.kind"), "required: \"locomotive\" or \"wagon\""))?;
        let base = self.base.unwrap_or(match kind {
            Kind::Locomotive => Preset::LocomotiveSd90mac,
            Kind::Wagon => Preset::WagonLoaded,
        });
        let mut v = base.params();
        v.kind = match kind {
            Kind::Locomotive => VehicleKind::Locomotive,
            Kind::Wagon => VehicleKind::Wagon,
        };
        if let Some(a) = self.axles {
            if !matches!(a, 2 | 4 | 6 | 8) {
                return Err(err(format!("{path}.axles"), format!("must be 2, 4, 6 or 8 (two bogies), got {a}")));
            }
            v.axles_per_bogie = a as usize / 2;
        }
        let s = &self;
        override_field!(v, s, path,
            carbody_mass_kg: 1_000.0, 400_000.0;
            carbody_pitch_inertia_kgm2: 1.0, 1e8;
            bogie_mass_kg: 100.0, 20_000.0;
            bogie_pitch_inertia_kgm2: 1.0, 1e6;
            wheelset_mass_kg: 100.0, 5_000.0;
            wheelset_inertia_kgm2: 1.0, 5_000.0;
            wheel_radius_m: 0.3, 0.7;
            primary_stiffness_x_n_per_m: 1e3, 1e10;
            primary_damping_x_ns_per_m: 1e2, 1e9;
            primary_stiffness_z_n_per_m: 1e4, 1e10;
            primary_damping_z_ns_per_m: 1e2, 1e9;
            secondary_stiffness_x_n_per_m: 1e3, 1e10;
            secondary_damping_x_ns_per_m: 1e2, 1e9;
            secondary_stiffness_z_n_per_m: 1e3, 1e10;
            secondary_damping_z_ns_per_m: 1e2, 1e9;
            bogie_half_spacing_m: 1.0, 20.0;
            axle_spacing_m: 0.5, 5.0;
            secondary_height_m: 0.0, 5.0;
            bogie_secondary_height_m: 0.0, 3.0;
            primary_height_m: 0.0, 3.0;
            coupler_height_m: -3.0, 3.0;
            drag_coefficient: 0.0, 100.0;
            frontal_area_m2: 0.0, 30.0;
            length_m: 5.0, 60.0;
        );
        if v.length_m < 2.0 * (v.bogie_half_spacing_m + v.axle_spacing_m) {
            return Err(err(
                format!("{path}.length_m"),
                format!("must cover the outer axles, at least {} m", 2.0 * (v.bogie_half_spacing_m + v.axle_spacing_m)),
            ));
        }
        Ok(v)
    }
}

impl PredictRequest {
    /// Parses JSON text into a request (malformed JSON, wrong types and unknown fields fail
    /// here, with serde's line and column).
    pub fn from_json(text: &str) -> Result<Self, serde_json::Error> {
        serde_json::from_str(text)
    }

    /// Validates against the default limits.
    pub fn into_scenario(self) -> Result<Scenario, RequestError> {
        self.into_scenario_with(&Limits::default())
    }

    /// Validates and converts units: the only way into the engine.
    pub fn into_scenario_with(self, limits: &Limits) -> Result<Scenario, RequestError> {
        // Consist.
        if self.consist.is_empty() {
            return Err(err("consist", "must list at least one vehicle"));
        }
        let mut vehicles = Vec::new();
        for (i, e) in self.consist.into_iter().enumerate() {
            let path = format!("consist[{i}]");
            let batch: Vec<VehicleParams> = match (e.preset, e.vehicle) {
                (Some(p), None) => {
                    let count = e.count.unwrap_or(1);
                    if count == 0 || count as usize > limits.max_vehicles {
                        return Err(err(
                            format!("{path}.count"),
                            format!("must be between 1 and {}, got {count}", limits.max_vehicles),
                        ));
                    }
                    if vehicles.len() + count as usize > limits.max_vehicles {
                        return Err(err("consist", format!("at most {} vehicles", limits.max_vehicles)));
                    }
                    vec![p.params(); count as usize]
                }
                (None, Some(v)) => {
                    if e.count.is_some() {
                        return Err(err(format!("{path}.count"), "applies to presets only"));
                    }
                    vec![v.into_params(&format!("{path}.vehicle"))?]
                }
                (Some(_), Some(_)) => return Err(err(path, "give either \"preset\" or \"vehicle\", not both")),
                (None, None) => return Err(err(path, "needs \"preset\" or \"vehicle\"")),
            };
            vehicles.extend(batch);
            if vehicles.len() > limits.max_vehicles {
                return Err(err("consist", format!("at most {} vehicles", limits.max_vehicles)));
            }
        }
        let locomotives = vehicles.iter().filter(|v| v.kind == VehicleKind::Locomotive).count();
        if locomotives == 0 {
            return Err(err("consist", "needs at least one locomotive: only locomotives brake dynamically"));
        }
        if locomotives > limits.max_locomotives {
            return Err(err("consist", format!("at most {} locomotives, got {locomotives}", limits.max_locomotives)));
        }
        let v0 = bounded("initial_speed_kmh", self.initial_speed_kmh, MIN_SPEED_KMH, MAX_SPEED_KMH)?;

        // Adhesion.
        let a = self.adhesion;
        let interp = match a.interpolation {
            Some(InterpolationSpec::Step) => Interpolation::Step,
            _ => Interpolation::Linear,
        };
        let forms = [
            a.constant.is_some(),
            a.by_time_s.is_some(),
            a.by_distance_m.is_some(),
            a.by_speed_kmh.is_some(),
            a.curtius_kniffler.is_some(),
        ];
        if forms.iter().filter(|&&f| f).count() != 1 {
            return Err(err(
                "adhesion",
                "give exactly one of constant, by_time_s, by_distance_m, by_speed_kmh, curtius_kniffler",
            ));
        }
        if a.interpolation.is_some() && (a.constant.is_some() || a.curtius_kniffler.is_some()) {
            return Err(err("adhesion.interpolation", "applies to tables only"));
        }
        let adhesion = if let Some(mu) = a.constant {
            Adhesion::Constant(bounded("adhesion.constant", mu, MIN_MU, 1.0)?)
        } else if let Some(r) = &a.by_time_s {
            Adhesion::ByTime(table("adhesion.by_time_s", r, interp, limits, 0.0, 1e5)?)
        } else if let Some(r) = &a.by_distance_m {
            Adhesion::ByDistance(table("adhesion.by_distance_m", r, interp, limits, -1e5, 1e6)?)
        } else if let Some(r) = &a.by_speed_kmh {
            Adhesion::BySpeed(table("adhesion.by_speed_kmh", r, interp, limits, 0.0, 400.0)?)
        } else {
            let f = a.curtius_kniffler.map(|c| c.factor).unwrap_or(1.0);
            Adhesion::CurtiusKniffler { factor: positive("adhesion.curtius_kniffler.factor", f, 1.5)? }
        };

        // Braking.
        let b = self.braking.unwrap_or_default();
        let motor = match b.motor.unwrap_or(MotorSpec::Ac) {
            MotorSpec::Dc => MotorKind::Dc,
            MotorSpec::Ac => MotorKind::Ac,
        };
        let c = b.control.unwrap_or(ControlSpec { mrac: Some(MracSpec::default()), ..Default::default() });
        let n_forms = [c.mrac.is_some(), c.notch.is_some(), c.pid.is_some()].iter().filter(|&&f| f).count();
        if n_forms != 1 {
            return Err(err("braking.control", "give exactly one of mrac, notch, pid"));
        }
        let control = if let Some(p) = c.notch {
            if !(1..=3).contains(&p) {
                return Err(err("braking.control.notch", format!("must be 1, 2 or 3, got {p}")));
            }
            Control::Notch { position: p }
        } else if let Some(m) = c.mrac {
            Control::Mrac(m.into_params()?)
        } else if let Some(p) = c.pid {
            Control::Pid(p.into_params()?)
        } else {
            return Err(err("braking.control", "give exactly one of mrac, notch, pid"));
        };
        let application = Application {
            delay_s: bounded("braking.application_delay_s", b.application_delay_s.unwrap_or(1.0), 0.0, 60.0)?,
            ramp_s: bounded("braking.application_ramp_s", b.application_ramp_s.unwrap_or(4.0), 0.0, 60.0)?,
        };
        let air_brake = match b.air_brake {
            None => (motor == MotorKind::Dc).then(AirBrake::default),
            Some(None) => None,
            Some(Some(ab)) => {
                let d = AirBrake::default();
                let on =
                    bounded("braking.air_brake.on_below_kmh", ab.on_below_kmh.unwrap_or(d.on_below_kmh), 0.5, 200.0)?;
                let full =
                    bounded("braking.air_brake.full_at_kmh", ab.full_at_kmh.unwrap_or(d.full_at_kmh), 0.0, 200.0)?;
                if full >= on {
                    return Err(err(
                        "braking.air_brake.full_at_kmh",
                        format!("must be below on_below_kmh ({on}), got {full}"),
                    ));
                }
                let tq = bounded("braking.air_brake.torque_nm", ab.torque_nm.unwrap_or(d.torque_nm), 0.0, 50_000.0)?;
                Some(AirBrake { on_below_kmh: on, full_at_kmh: full, torque_nm: tq, ..d })
            }
        };
        let braking =
            Braking { motor, dc: DcMotor::default(), ac: AcMotor::default(), control, application, air_brake };

        // Track.
        let t = self.track.unwrap_or_default();
        let mut gradient = Vec::new();
        for (i, r) in t.gradient_permille.unwrap_or_default().iter().enumerate() {
            let x = bounded(&format!("track.gradient_permille[{i}][0]"), r[0], -1e5, 1e6)?;
            let g = bounded(&format!("track.gradient_permille[{i}][1]"), r[1], -60.0, 60.0)?;
            if let Some(&(px, _)) = gradient.last() {
                if x <= px {
                    return Err(err(
                        format!("track.gradient_permille[{i}][0]"),
                        format!("must be strictly increasing, {x} follows {px}"),
                    ));
                }
            }
            gradient.push((x, g));
        }
        if gradient.len() > limits.max_table_rows {
            return Err(err("track.gradient_permille", format!("at most {} rows", limits.max_table_rows)));
        }
        let mut curves = Vec::new();
        for (i, c) in t.curves.unwrap_or_default().into_iter().enumerate() {
            let from = bounded(&format!("track.curves[{i}].from_m"), c.from_m, -1e5, 1e6)?;
            let to = bounded(&format!("track.curves[{i}].to_m"), c.to_m, -1e5, 1e6)?;
            if to <= from {
                return Err(err(format!("track.curves[{i}].to_m"), format!("must exceed from_m ({from}), got {to}")));
            }
            let radius = bounded(&format!("track.curves[{i}].radius_m"), c.radius_m, 50.0, 1e6)?;
            curves.push(Curve { from_m: from, to_m: to, radius_m: radius });
        }
        if curves.len() > limits.max_table_rows {
            return Err(err("track.curves", format!("at most {} curves", limits.max_table_rows)));
        }
        let track = Track { gradient_permille: gradient, curves };

        // Model.
        let m = self.model.unwrap_or_default();
        let d = ModelOptions::default();
        let cs = m.coupler.unwrap_or_default();
        let law = match (&cs.linear, &cs.slack) {
            (Some(_), Some(_)) => return Err(err("model.coupler", "give either linear or slack, not both")),
            (_, Some(sl)) => CouplerLaw::Slack {
                slack_m: bounded("model.coupler.slack.slack_m", sl.slack_m.unwrap_or(0.03), 0.0, 0.2)?,
            },
            _ => CouplerLaw::Linear,
        };
        let coupler = CouplerParams {
            stiffness_n_per_m: bounded(
                "model.coupler.stiffness_n_per_m",
                cs.stiffness_n_per_m.unwrap_or(d.coupler.stiffness_n_per_m),
                1e5,
                1e11,
            )?,
            damping_ns_per_m: bounded(
                "model.coupler.damping_ns_per_m",
                cs.damping_ns_per_m.unwrap_or(d.coupler.damping_ns_per_m),
                1e3,
                1e10,
            )?,
            law,
        };
        let model = ModelOptions {
            fidelity: match m.fidelity.unwrap_or(FidelitySpec::Full) {
                FidelitySpec::Full => Fidelity::Full,
                FidelitySpec::Reduced => Fidelity::Reduced,
            },
            coupler,
            resistance: match m.resistance.unwrap_or(ResistanceSpec::Arema) {
                ResistanceSpec::Arema => ResistanceForm::Arema,
                ResistanceSpec::Seed => ResistanceForm::Seed,
            },
            aero_drag: m.aero_drag.unwrap_or(true),
            solver: match m.solver.unwrap_or(SolverSpec::Implicit) {
                SolverSpec::Implicit => SolverKind::Implicit,
                SolverSpec::ExplicitReference => SolverKind::ExplicitReference,
            },
            rtol: bounded("model.rtol", m.rtol.unwrap_or(d.rtol), 1e-10, 1e-2)?,
            contact: ContactGeometry::default(),
            lockup_creepage: bounded(
                "model.lockup_creepage",
                m.lockup_creepage.unwrap_or(d.lockup_creepage),
                0.005,
                0.5,
            )?,
            low_speed_mps: bounded("model.low_speed_mps", m.low_speed_mps.unwrap_or(d.low_speed_mps), 0.001, 0.1)?,
            max_distance_m: bounded(
                "model.max_distance_m",
                m.max_distance_m.unwrap_or(d.max_distance_m),
                100.0,
                100_000.0,
            )?,
            max_time_s: bounded("model.max_time_s", m.max_time_s.unwrap_or(d.max_time_s), 10.0, 7_200.0)?,
            energy_audit: m.energy_audit.unwrap_or(false),
            disturbances: disturbances(m.disturbances.unwrap_or_default(), limits)?,
        };

        // Output.
        let o = self.output.unwrap_or_default();
        let interval = bounded("output.trace_interval_s", o.trace_interval_s.unwrap_or(0.5), 0.01, 60.0)?;
        let trace = o.trace.unwrap_or(false) || o.trace_interval_s.is_some();
        if trace && model.max_time_s / interval > limits.max_trace_points as f64 {
            return Err(err(
                "output.trace_interval_s",
                format!(
                    "at most {} trace points: with max_time_s {} the interval must be at least {} s",
                    limits.max_trace_points,
                    model.max_time_s,
                    model.max_time_s / limits.max_trace_points as f64
                ),
            ));
        }
        let output = OutputOptions { trace_interval_s: trace.then_some(interval) };

        Ok(Scenario { vehicles, initial_speed_mps: v0 / 3.6, adhesion, braking, track, model, output })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn base() -> serde_json::Value {
        serde_json::json!({
            "consist": [{"preset": "locomotive_sd90mac"}, {"preset": "wagon_loaded", "count": 2}],
            "initial_speed_kmh": 54.0,
            "adhesion": {"constant": 0.4},
            "braking": {"motor": "dc", "control": {"notch": 2}}
        })
    }

    fn parse(v: serde_json::Value) -> Result<Scenario, String> {
        let r: PredictRequest = serde_json::from_value(v).map_err(|e| e.to_string())?;
        r.into_scenario().map_err(|e| e.to_string())
    }

    #[test]
    fn base_request_parses_with_defaults() {
        let s = parse(base()).unwrap();
        assert_eq!(s.vehicles.len(), 3);
        assert!((s.initial_speed_mps - 15.0).abs() < 1e-12);
        assert!(s.braking.air_brake.is_some(), "DC defaults to the air brake on");
    }

    #[test]
    fn unknown_fields_are_rejected() {
        let mut v = base();
        v["initial_speed_kph"] = serde_json::json!(54);
        assert!(parse(v).unwrap_err().contains("initial_speed_kph"));
    }

    #[test]
    fn errors_name_field_and_bound() {
        let mut v = base();
        v["initial_speed_kmh"] = serde_json::json!(300);
        let e = parse(v).unwrap_err();
        assert!(e.contains("initial_speed_kmh") && e.contains("250"), "{e}");
        let mut v = base();
        v["adhesion"] = serde_json::json!({"constant": 1.5});
        assert!(parse(v).unwrap_err().contains("adhesion.constant"));
        let mut v = base();
        v["consist"] = serde_json::json!([]);
        assert!(parse(v).unwrap_err().starts_with("consist"));
        let mut v = base();
        v["consist"][1] = serde_json::json!({"vehicle": {"kind": "wagon", "carbody_mass_kg": -5}});
        assert!(parse(v).unwrap_err().contains("consist[1].vehicle.carbody_mass_kg"));
        let mut v = base();
        v["adhesion"] = serde_json::json!({"by_time_s": [[0, 0.3], [0, 0.2]]});
        assert!(parse(v).unwrap_err().contains("strictly increasing"));
        let mut v = base();
        v["consist"] = serde_json::json!([{"preset": "locomotive_sd90mac", "count": 30}]);
        assert!(parse(v).unwrap_err().contains("at most 24 locomotives"));
    }

    #[test]
    fn air_brake_null_turns_it_off() {
        let mut v = base();
        v["braking"]["air_brake"] = serde_json::Value::Null;
        assert!(parse(v).unwrap().braking.air_brake.is_none());
    }
}
