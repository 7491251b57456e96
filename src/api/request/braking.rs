//! Brakes: the motor, the dynamic-brake control (MRAC, PID or a fixed notch), the application
//! ramp and the seed's low-speed air brake. Defaults come from the engine's own `Default`s.

use crate::api::bounds;
use crate::api::error::{err, num, RequestError};
use crate::engine::brakes::pneumatic::{ApplicationKind, LocomotiveAir, Pneumatic, Shoe, VehicleBrake};
use crate::engine::brakes::{AcMotor, AirBrake, Application, DcMotor, MotorKind};
use crate::engine::control::{Arrangement, DesiredOutput, Measurement, MracParams, PidParams, SlopeEstimator};
use crate::engine::scenario::{Braking, Control};
use serde::{Deserialize, Serialize};
use utoipa::ToSchema;

super::mirror_enum! {
    /// Motor type.
    MotorSpec => MotorKind {
        /// DC motors, current controlled.
        Dc,
        /// AC induction motors, excitation-frequency controlled.
        Ac,
    }
}

super::mirror_enum! {
    /// Which axles one controller measures and drives.
    ArrangementSpec => Arrangement {
        /// Each locomotive axle its own controller (default).
        PerAxle,
        /// One controller per locomotive on the first wheelset drives every axle (ch. 5.3.3).
        FirstAxle,
    }
}

/// How a controller measures its plant output y_p.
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

/// MRAC gains and design (chapter 5). Every field optional with the dissertation's default.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct MracSpec {
    /// Adaptation gain γ. Default 500.
    pub gamma: Option<f64>,
    /// Reference-model natural frequency (rad/s). Default 5.
    pub omega_n_rad_s: Option<f64>,
    /// Reference-model damping ratio. Default 0.7.
    pub zeta: Option<f64>,
    /// `per_axle` (default) or `first_axle`.
    pub arrangement: Option<ArrangementSpec>,
    /// Desired normalized creep force at low speed. Default 0.75.
    pub desired_at_low_speed: Option<f64>,
    /// Desired normalized creep force at high speed. Default 0.55.
    pub desired_at_high_speed: Option<f64>,
    /// Speed up to which the low-speed value holds (km/h). Default 40.
    pub desired_low_speed_kmh: Option<f64>,
    /// Speed from which the high-speed value holds (km/h); above `desired_low_speed_kmh`.
    /// Default 90.
    pub desired_high_speed_kmh: Option<f64>,
    /// Initial feedforward gain φ₁. Default 1 (the first command is u_c itself).
    pub initial_phi1: Option<f64>,
    /// `calibrated` (default), `estimated` or `ideal`: how the controller measures y_p. The
    /// reduced model has no estimator states: it reads `estimated` as `calibrated`, at the
    /// static axle loads.
    pub measurement: Option<MeasurementSpec>,
    /// Initial feedback gain φ₂. Default 1 (negative feedback from the start, so the
    /// command falls the moment creep saturates).
    pub initial_phi2: Option<f64>,
}

const MRAC: &str = "braking.control.mrac";

impl MracSpec {
    fn into_params(self) -> Result<MracParams, RequestError> {
        let d = MracParams::default();
        let dd = d.desired;
        let f = |name: &str| format!("{MRAC}.{name}");
        let desired = DesiredOutput {
            at_low: bounds::MRAC_DESIRED
                .check(&f("desired_at_low_speed"), self.desired_at_low_speed.unwrap_or(dd.at_low))?,
            at_high: bounds::MRAC_DESIRED
                .check(&f("desired_at_high_speed"), self.desired_at_high_speed.unwrap_or(dd.at_high))?,
            low_kmh: bounds::MRAC_DESIRED_LOW_KMH
                .check(&f("desired_low_speed_kmh"), self.desired_low_speed_kmh.unwrap_or(dd.low_kmh))?,
            high_kmh: bounds::MRAC_DESIRED_HIGH_KMH
                .check(&f("desired_high_speed_kmh"), self.desired_high_speed_kmh.unwrap_or(dd.high_kmh))?,
        };
        if desired.high_kmh <= desired.low_kmh {
            return Err(err(
                f("desired_high_speed_kmh"),
                format!("must exceed desired_low_speed_kmh ({}), got {}", num(desired.low_kmh), num(desired.high_kmh)),
            ));
        }
        Ok(MracParams {
            gamma: bounds::MRAC_GAMMA.check(&f("gamma"), self.gamma.unwrap_or(d.gamma))?,
            omega_n_rad_s: bounds::MRAC_OMEGA_N
                .check(&f("omega_n_rad_s"), self.omega_n_rad_s.unwrap_or(d.omega_n_rad_s))?,
            zeta: bounds::MRAC_ZETA.check(&f("zeta"), self.zeta.unwrap_or(d.zeta))?,
            arrangement: self.arrangement.map_or(d.arrangement, Arrangement::from),
            measurement: self.measurement.map_or(d.measurement, Measurement::from),
            desired,
            initial_phi1: bounds::MRAC_INITIAL_PHI
                .check(&f("initial_phi1"), self.initial_phi1.unwrap_or(d.initial_phi1))?,
            initial_phi2: bounds::MRAC_INITIAL_PHI
                .check(&f("initial_phi2"), self.initial_phi2.unwrap_or(d.initial_phi2))?,
            ..d
        })
    }
}

/// PID gains (the baseline), on the same output and target as the MRAC.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct PidSpec {
    /// Proportional gain. Default 2.
    pub kp: Option<f64>,
    /// Integral gain (1/s). Default 60.
    pub ki: Option<f64>,
    /// Derivative gain (s). Default 0.
    pub kd: Option<f64>,
    /// Derivative filter time constant (s). Default 0.02.
    pub derivative_filter_s: Option<f64>,
    /// `per_axle` (default) or `first_axle`.
    pub arrangement: Option<ArrangementSpec>,
    /// `calibrated` (default) or `ideal`: the same measured output as the MRAC's.
    pub measurement: Option<MeasurementSpec>,
}

const PID: &str = "braking.control.pid";

impl PidSpec {
    fn into_params(self) -> Result<PidParams, RequestError> {
        let d = PidParams::default();
        let f = |name: &str| format!("{PID}.{name}");
        let measurement = match self.measurement {
            Some(MeasurementSpec::Estimated) => {
                return Err(err(
                    f("measurement"),
                    "the PID reads `calibrated` or `ideal`; `estimated` (online S_T) is an MRAC option",
                ))
            }
            Some(m) => m.into(),
            None => d.measurement,
        };
        Ok(PidParams {
            kp: bounds::PID_KP.check(&f("kp"), self.kp.unwrap_or(d.kp))?,
            ki: bounds::PID_KI.check(&f("ki"), self.ki.unwrap_or(d.ki))?,
            kd: bounds::PID_KD.check(&f("kd"), self.kd.unwrap_or(d.kd))?,
            derivative_filter_s: bounds::PID_DERIVATIVE_FILTER_S
                .check(&f("derivative_filter_s"), self.derivative_filter_s.unwrap_or(d.derivative_filter_s))?,
            arrangement: self.arrangement.map_or(d.arrangement, Arrangement::from),
            measurement,
            ..d
        })
    }
}

/// Dynamic-brake control: exactly one of `mrac`, `notch`, `pid` (an object with one key).
/// Default MRAC.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, ToSchema)]
#[serde(rename_all = "snake_case", deny_unknown_fields)]
pub enum ControlSpec {
    /// Model Reference Adaptive Control (chapter 5), the default.
    Mrac(MracSpec),
    /// Fixed position 1, 2 or 3 (chapter 4).
    Notch(u8),
    /// PID baseline.
    Pid(PidSpec),
}

impl ControlSpec {
    fn into_control(self) -> Result<Control, RequestError> {
        match self {
            ControlSpec::Mrac(m) => Ok(Control::Mrac(m.into_params()?)),
            ControlSpec::Notch(p) => {
                if !bounds::NOTCH.contains(&p) {
                    let (lo, hi) = (bounds::NOTCH.start(), bounds::NOTCH.end());
                    return Err(err("braking.control.notch", format!("must be between {lo} and {hi}, got {p}")));
                }
                Ok(Control::Notch { position: p })
            }
            ControlSpec::Pid(p) => Ok(Control::Pid(p.into_params()?)),
        }
    }
}

/// The seed's low-speed air-brake schedule (physics.md §5).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct AirBrakeSpec {
    /// Speed below which it applies (km/h). Default 15.
    pub on_below_kmh: Option<f64>,
    /// Speed at which it is full (km/h), below `on_below_kmh`. Default 5.
    pub full_at_kmh: Option<f64>,
    /// Full torque per wheelset (N·m). Default 5,000.
    pub torque_nm: Option<f64>,
}

impl AirBrakeSpec {
    fn into_air_brake(self) -> Result<AirBrake, RequestError> {
        let d = AirBrake::default();
        let on = bounds::AIR_ON_BELOW_KMH
            .check("braking.air_brake.on_below_kmh", self.on_below_kmh.unwrap_or(d.on_below_kmh))?;
        let full = bounds::AIR_FULL_AT_KMH
            .check("braking.air_brake.full_at_kmh", self.full_at_kmh.unwrap_or(d.full_at_kmh))?;
        if full >= on {
            return Err(err(
                "braking.air_brake.full_at_kmh",
                format!("must be below on_below_kmh ({}), got {}", num(on), num(full)),
            ));
        }
        let torque_nm =
            bounds::AIR_TORQUE_NM.check("braking.air_brake.torque_nm", self.torque_nm.unwrap_or(d.torque_nm))?;
        Ok(AirBrake { on_below_kmh: on, full_at_kmh: full, torque_nm, ..d })
    }
}

/// The automatic air brake's application (airbrake.md).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize, ToSchema)]
#[serde(rename_all = "snake_case")]
pub enum ApplicationSpec {
    /// 48 kPa reduction: 121 kPa in the cylinders.
    MinimumService,
    /// A service reduction of `reduction_kpa` (48–179): 2.5 × the reduction, at most 441 kPa.
    Service,
    /// 179 kPa reduction, the PTC penalty: 441 kPa.
    FullService,
    /// Emergency: 531 kPa, faster propagation and build-up.
    Emergency,
}

impl ApplicationSpec {
    /// The application's name in requests.
    pub fn name(self) -> &'static str {
        match self {
            ApplicationSpec::MinimumService => "minimum_service",
            ApplicationSpec::Service => "service",
            ApplicationSpec::FullService => "full_service",
            ApplicationSpec::Emergency => "emergency",
        }
    }
}

super::mirror_enum! {
    /// What the locomotives' own air brakes do.
    LocomotiveAirSpec => LocomotiveAir {
        /// Released while the dynamic brake works (default).
        BailOff,
        /// Applied like the cars'.
        Apply,
    }
}

/// Brake-shoe material.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize, ToSchema)]
#[serde(rename_all = "snake_case")]
pub enum ShoeSpec {
    /// High-friction composition shoe (default).
    Composition,
    /// Cast-iron shoe (Karwatzki's friction).
    CastIron,
}

/// The automatic air brake of every vehicle (airbrake.md). Unset numbers take the
/// application's defaults.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct PneumaticSpec {
    /// `minimum_service`, `service` (needs `reduction_kpa`), `full_service` or `emergency`.
    pub application: ApplicationSpec,
    /// Electronically controlled pneumatic brakes: every vehicle applies at once. Default false.
    pub ecp: Option<bool>,
    /// With distributed power the lead unit of every remote locomotive group vents the pipe on a
    /// radio command (a group's trailing units only relay it). Default true.
    pub dp_radio: Option<bool>,
    /// From the brake request to the application at the venting vehicles (s). Default 0.
    pub delay_s: Option<f64>,
    /// Brake-pipe reduction of a `service` application (kPa), 48–179; a 422 with any other
    /// application.
    pub reduction_kpa: Option<f64>,
    /// Speed of the application along the brake pipe (m/s). Default 152 (service), 274
    /// (emergency).
    pub propagation_mps: Option<f64>,
    /// Brake-cylinder time constant (s). Default 7 (service), 3 (emergency).
    pub cylinder_time_constant_s: Option<f64>,
    /// Brake-cylinder pressure every vehicle goes to (kPa), 1–700. Default the application's:
    /// 121 (minimum service), 2.5 × `reduction_kpa` up to 441 (service), 441 (full service, the
    /// 64 psi equalization from a 90 psi pipe), 531 (emergency, 77 psi).
    pub cylinder_kpa: Option<f64>,
    /// `bail_off` (default) or `apply`: the locomotives' own air brakes.
    pub locomotive: Option<LocomotiveAirSpec>,
}

const PNEUMATIC: &str = "braking.pneumatic";

impl PneumaticSpec {
    /// The engine's air brake, every number checked under its own name.
    pub fn into_pneumatic(self) -> Result<Pneumatic, RequestError> {
        let f = |name: &str| format!("{PNEUMATIC}.{name}");
        let reduction = self.reduction_kpa.map(|r| bounds::REDUCTION_KPA.check(&f("reduction_kpa"), r)).transpose()?;
        let application = match self.application {
            ApplicationSpec::Service => ApplicationKind::Service {
                reduction_kpa: reduction
                    .ok_or_else(|| err(f("reduction_kpa"), "required with a `service` application (48–179 kPa)"))?,
            },
            // A reduction is what a `service` application is; the others have their own
            // (minimum service, equalization, emergency), and a number that would be ignored is
            // refused rather than silently dropped.
            other if reduction.is_some() => {
                return Err(err(
                    f("reduction_kpa"),
                    format!("only read with a `service` application, not `{}`", other.name()),
                ))
            }
            ApplicationSpec::MinimumService => ApplicationKind::MinimumService,
            ApplicationSpec::FullService => ApplicationKind::FullService,
            ApplicationSpec::Emergency => ApplicationKind::Emergency,
        };
        let d = Pneumatic::new(application);
        Ok(Pneumatic {
            ecp: self.ecp.unwrap_or(d.ecp),
            dp_radio: self.dp_radio.unwrap_or(d.dp_radio),
            delay_s: bounds::PNEUMATIC_DELAY_S.check(&f("delay_s"), self.delay_s.unwrap_or(d.delay_s))?,
            propagation_mps: bounds::PROPAGATION_MPS
                .check(&f("propagation_mps"), self.propagation_mps.unwrap_or(d.propagation_mps))?,
            cylinder_time_constant_s: bounds::CYLINDER_TIME_CONSTANT_S.check(
                &f("cylinder_time_constant_s"),
                self.cylinder_time_constant_s.unwrap_or(d.cylinder_time_constant_s),
            )?,
            cylinder_kpa: bounds::CYLINDER_KPA
                .check(&f("cylinder_kpa"), self.cylinder_kpa.unwrap_or(d.cylinder_kpa))?,
            locomotive: self.locomotive.map_or(d.locomotive, LocomotiveAir::from),
            ..d
        })
    }
}

/// A vehicle's air-brake equipment, per consist entry or explicit vehicle: unset values keep
/// the vehicle's (docs/airbrake.md: NBR 0.065 loaded car, an empty car's by its empty/load
/// device, 0.096 for `wagon_empty`; 0.25 locomotive; rigging efficiency 0.83; composition
/// shoes). The defaults before model version m6 were NBR 0.08 loaded, 0.25 empty and rigging
/// efficiency 1: stating those gives the earlier numbers.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct VehicleBrakeSpec {
    /// Net braking ratio at 345 kPa (50 psi) cylinder pressure (-), 0.01–0.6.
    pub net_braking_ratio: Option<f64>,
    /// Rigging efficiency (-), 0.3–1: the share of the design shoe force that reaches the treads.
    /// Default 0.83.
    pub rigging_efficiency: Option<f64>,
    /// `composition` or `cast_iron`. An unknown name is refused with 422.
    #[schema(value_type = Option<ShoeSpec>)]
    pub shoe: Option<String>,
    /// Factor on the shoe's friction law (-), 0.2–1.5: below 1 a worn, glazed, wet or hot shoe.
    /// Default 1, the law as tabulated (docs/airbrake.md).
    pub friction_factor: Option<f64>,
}

impl VehicleBrakeSpec {
    /// `base` with this entry's overrides, checked under `path` (the `brake` object's path).
    pub fn apply(&self, base: VehicleBrake, path: &str) -> Result<VehicleBrake, RequestError> {
        let net_braking_ratio = match self.net_braking_ratio {
            Some(x) => bounds::NET_BRAKING_RATIO.check(&format!("{path}.net_braking_ratio"), x)?,
            None => base.net_braking_ratio,
        };
        let rigging_efficiency = match self.rigging_efficiency {
            Some(x) => bounds::RIGGING_EFFICIENCY.check(&format!("{path}.rigging_efficiency"), x)?,
            None => base.rigging_efficiency,
        };
        let shoe = match self.shoe.as_deref() {
            None => base.shoe,
            Some("composition") => Shoe::Composition,
            Some("cast_iron") => Shoe::CastIron,
            Some(other) => {
                return Err(err(
                    format!("{path}.shoe"),
                    format!("must be \"composition\" or \"cast_iron\", got {other:?}"),
                ))
            }
        };
        let friction_factor = match self.friction_factor {
            Some(x) => bounds::SHOE_FRICTION_FACTOR.check(&format!("{path}.friction_factor"), x)?,
            None => base.friction_factor,
        };
        Ok(VehicleBrake { net_braking_ratio, rigging_efficiency, shoe, friction_factor })
    }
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
    /// Delay before the dynamic brake starts (s). Default 1.
    pub application_delay_s: Option<f64>,
    /// Rise time to full command (s). Default 4.
    pub application_ramp_s: Option<f64>,
    /// Air brake; `null` turns it off. Absent: on (15 → 5 km/h, 5,000 N·m) with DC motors, and
    /// with AC motors where the track falls anywhere (an AC brake fades below 3 km/h, and
    /// nothing would hold the stopped train); off on AC otherwise (the seed's AC runs brake
    /// dynamically to standstill) and whenever `pneumatic` is given.
    #[serde(default, deserialize_with = "some_null", skip_serializing_if = "Option::is_none")]
    #[schema(value_type = Option<AirBrakeSpec>)]
    pub air_brake: Option<Option<AirBrakeSpec>>,
    /// The automatic air brake of every vehicle (airbrake.md); absent: none. With it, the
    /// seed's low-speed `air_brake` is off unless given.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub pneumatic: Option<PneumaticSpec>,
    /// Whether the locomotives' dynamic brake is credited, braking under `control`. Without
    /// `pneumatic` the default is true (the dissertation's dynamic-brake stop). With a
    /// `pneumatic` application the default is false: a penalty or emergency application opens
    /// the pneumatic control switch, which drops the dynamic brake on most locomotives, so
    /// `true` there is the statement that the locomotives are equipped to hold it.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub dynamic_brake: Option<bool>,
}

impl BrakingSpec {
    /// The engine's brakes; `falling`: the track falls somewhere.
    pub fn into_braking(self, falling: bool) -> Result<Braking, RequestError> {
        let motor = self.motor.map_or(MotorKind::Ac, MotorKind::from);
        let control = match self.control {
            Some(c) => c.into_control()?,
            None => Control::Mrac(MracParams::default()),
        };
        let d = Application::default();
        let application = Application {
            delay_s: bounds::APPLICATION_S
                .check("braking.application_delay_s", self.application_delay_s.unwrap_or(d.delay_s))?,
            ramp_s: bounds::APPLICATION_S
                .check("braking.application_ramp_s", self.application_ramp_s.unwrap_or(d.ramp_s))?,
        };
        let pneumatic = self.pneumatic.map(PneumaticSpec::into_pneumatic).transpose()?;
        let air_brake = match self.air_brake {
            None => ((motor == MotorKind::Dc || falling) && pneumatic.is_none()).then(AirBrake::default),
            Some(None) => None,
            Some(Some(ab)) => Some(ab.into_air_brake()?),
        };
        Ok(Braking {
            motor,
            dc: DcMotor::default(),
            ac: AcMotor::default(),
            control,
            application,
            air_brake,
            pneumatic,
            // No credit that a penalty does not give (the field's doc).
            dynamic_brake: self.dynamic_brake.unwrap_or(pneumatic.is_none()),
        })
    }
}
