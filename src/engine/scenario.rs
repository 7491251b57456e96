//! A validated prediction problem: what the engine simulates. Built from a request at the
//! edge (`crate::api`); everything here is already physically meaningful.

use super::adhesion::Adhesion;
use super::brakes::{AcMotor, AirBrake, Application, DcMotor, MotorKind, Pneumatic};
use super::contact::{ContactGeometry, FrictionLaw};
use super::control::{MracParams, PidParams};
use super::coupler::CouplerParams;
use super::disturbance::Disturbance;
use super::ptc::Uncertainty;
use super::resistance::ResistanceForm;
use super::track::Track;
use super::units::kmh_to_mps;
use super::vehicle::VehicleParams;

/// Standard gravity (m/s²).
pub const GRAVITY_MPS2: f64 = 9.81;

/// How the dynamic brake is commanded.
#[derive(Clone, Debug, PartialEq)]
pub enum Control {
    /// A fixed fraction of the available motor effort (chapter 4 positions 1–3).
    Notch {
        /// Position 1, 2 or 3.
        position: u8,
    },
    /// Model Reference Adaptive Control of the normalized creep force (chapter 5).
    Mrac(MracParams),
    /// PID on the same output and target, the baseline.
    Pid(PidParams),
    /// Open-loop torque rising at a fixed rate from the application delay, on every locomotive
    /// axle, regardless of the motor's limits: the rig test of the N/S_T calibration (ch. 5.3.2).
    /// Not offered to clients; `study calibrate` uses it.
    TorqueRamp {
        /// Rate of rise of the axle torque (N·m/s).
        rate_nm_per_s: f64,
    },
}

impl Control {
    /// Fraction of available effort commanded by a fixed notch; `None` for closed-loop control.
    pub fn notch_fraction(&self) -> Option<f64> {
        match self {
            Control::Notch { position } => Some(super::brakes::NOTCH_FRACTIONS[(*position as usize).clamp(1, 3) - 1]),
            Control::Mrac(_) | Control::Pid(_) | Control::TorqueRamp { .. } => None,
        }
    }
}

/// Brakes of the whole consist.
#[derive(Clone, Debug, PartialEq)]
pub struct Braking {
    /// Traction motor type of every locomotive.
    pub motor: MotorKind,
    /// DC motor data (used when `motor` is DC).
    pub dc: DcMotor,
    /// AC motor data (used when `motor` is AC).
    pub ac: AcMotor,
    /// Dynamic-brake command.
    pub control: Control,
    /// Dynamic-brake delay and ramp.
    pub application: Application,
    /// The seed's low-speed air-brake schedule on every wheelset, or none.
    pub air_brake: Option<AirBrake>,
    /// The automatic air brake of every vehicle (airbrake.md), or none (the seed cases).
    pub pneumatic: Option<Pneumatic>,
    /// Whether the locomotives brake dynamically under `control`. The request's default is true
    /// without a pneumatic application and false with one (`api::request::braking`).
    pub dynamic_brake: bool,
}

impl Braking {
    /// Whether the locomotives carry their closed-loop controllers (MRAC, PID) and reference
    /// models: only where the dynamic brake is credited. Without it a controller commands a
    /// motor that gives nothing, and its states only held the step size down (a 100-car stop
    /// in full service: 260 steps and 368 states at hybrid against 202 and 272, 154 steps at
    /// rigid against 97; the same stop within 1e-5).
    pub fn controls_motors(&self) -> bool {
        self.dynamic_brake
    }
}

/// Degrees of freedom of the vehicle model.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Fidelity {
    /// Carbody, bogies and wheelsets with pitch and vertical motion (chapter 3).
    Full,
    /// One degree of freedom per vehicle with quasi-static wheel spin, for long consists.
    Reduced,
    /// The locomotives (motors, controllers, wheel-slip dynamics) as in `Full`, every other
    /// vehicle lumped as in `Reduced`, coupled by the same coupler law.
    Hybrid,
    /// The train as one body with every vehicle's forces and quasi-static couplers
    /// ([`crate::engine::model::rigid`]): for the runs whose distance is all that is asked.
    Rigid,
    /// `Full` for trains of at most [`AUTO_HYBRID_ABOVE_VEHICLES`] vehicles, `Hybrid` for
    /// longer ones (the default).
    Auto,
}

impl Fidelity {
    /// The name a request and a report use.
    pub fn name(&self) -> &'static str {
        match self {
            Fidelity::Full => "full",
            Fidelity::Reduced => "reduced",
            Fidelity::Hybrid => "hybrid",
            Fidelity::Rigid => "rigid",
            Fidelity::Auto => "auto",
        }
    }
}

/// Under `Fidelity::Auto`, trains of more vehicles than this run at hybrid fidelity (-): the
/// seed cases (3 to 8 vehicles) keep their full-fidelity answers; on every seed case and
/// air-brake case measured, hybrid agreed with full within 0.07 % (tests/hybrid.rs).
pub const AUTO_HYBRID_ABOVE_VEHICLES: usize = 8;

/// Integrator.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum SolverKind {
    /// Linearly implicit, L-stable, error-controlled Rosenbrock method (order 2(3)) with the
    /// analytic sparse Jacobian (the default).
    Implicit,
    /// Adaptive explicit Runge–Kutta (Dormand–Prince 5(4)) with steps capped at 1 ms: the
    /// independent cross-check and benchmark baseline.
    ExplicitReference,
}

/// Numerical and modelling options.
#[derive(Clone, Debug, PartialEq)]
pub struct ModelOptions {
    /// Vehicle model. Default `Auto` (full up to [`AUTO_HYBRID_ABOVE_VEHICLES`] vehicles, hybrid beyond).
    pub fidelity: Fidelity,
    /// Coupler stiffness, damping and law.
    pub coupler: CouplerParams,
    /// Davis formula form.
    pub resistance: ResistanceForm,
    /// Whether aerodynamic drag acts.
    pub aero_drag: bool,
    /// Integrator.
    pub solver: SolverKind,
    /// Relative tolerance of the integrator (-). Default 1e-6.
    pub rtol: f64,
    /// Wheel–rail contact geometry and material.
    pub contact: ContactGeometry,
    /// How the friction coefficient falls with slip velocity past the creep curve's peak
    /// ([`FrictionLaw`]). Default Polach's falling friction, A 0.40, B 0.60 s/m.
    pub friction: FrictionLaw,
    /// Creepage above which an axle counts as sliding (wheel lock-up) (-). Default 0.05.
    pub lockup_creepage: f64,
    /// Low-speed threshold (m/s), default 0.01. The creepage denominator is
    /// `sqrt(V² + v_low²)`, Coulomb-like forces (rolling resistance, air-brake friction) are
    /// smoothed over v_low/10, and the stop is declared when the train's mean speed falls to
    /// v_low, the last v_low²/(2a) metres added at the deceleration reached there.
    pub low_speed_mps: f64,
    /// Give up and report `stopped: false` past this distance (m). Default 30,000.
    pub max_distance_m: f64,
    /// Give up and report `stopped: false` past this time (s). Default 1,800.
    pub max_time_s: f64,
    /// Integrate work and energy terms for an energy audit (costs time; off by default).
    pub energy_audit: bool,
    /// Square-wave plant disturbances (chapter 6 robustness study); none by default.
    pub disturbances: Vec<Disturbance>,
    /// End the run when the train's mean speed falls to this speed (m/s) instead of at
    /// standstill: the braking distance to a target speed (ptc.md, `POST /enforcement`). At or
    /// below `low_speed_mps` (the default 0) the run goes to standstill as usual.
    pub end_speed_mps: f64,
    /// Vehicle model of the runs whose distance alone is needed ([`Scenario::distance_fidelity`]);
    /// `None` (default): `Rigid` where the train runs at hybrid or reduced fidelity.
    pub distance_fidelity: Option<Fidelity>,
}

impl Default for ModelOptions {
    fn default() -> Self {
        Self {
            fidelity: Fidelity::Auto,
            coupler: CouplerParams::default(),
            resistance: ResistanceForm::Arema,
            aero_drag: true,
            solver: SolverKind::Implicit,
            rtol: 1e-6,
            contact: ContactGeometry::default(),
            friction: FrictionLaw::default(),
            lockup_creepage: 0.05,
            low_speed_mps: 0.01,
            max_distance_m: 30_000.0,
            max_time_s: 1_800.0,
            energy_audit: false,
            disturbances: Vec::new(),
            end_speed_mps: 0.0,
            distance_fidelity: None,
        }
    }
}

/// What to record besides the summary.
#[derive(Clone, Debug, PartialEq, Default)]
pub struct OutputOptions {
    /// Sample a trace every this many seconds; `None` for no trace.
    pub trace_interval_s: Option<f64>,
    /// Only the stop is asked of the run: its distance and time, whether and why not it
    /// stopped, and whether and where a wheel slid ([`Scenario::for_distance`]). The per-axle
    /// creep peaks of the rigid group's wagons, the coupler envelope and the highest cylinder
    /// pressure are then not recorded (reported as zero); every verdict is as in a full run.
    pub distance_only: bool,
}

/// One validated prediction problem.
#[derive(Clone, Debug, PartialEq)]
pub struct Scenario {
    /// Vehicles front first.
    pub vehicles: Vec<VehicleParams>,
    /// Speed when braking is requested (m/s).
    pub initial_speed_mps: f64,
    /// Adhesion model.
    pub adhesion: Adhesion,
    /// Brakes.
    pub braking: Braking,
    /// Gradient and curves.
    pub track: Track,
    /// Model and solver options.
    pub model: ModelOptions,
    /// Trace options.
    pub output: OutputOptions,
    /// Uncertain factors to sample (ptc.md); `None`: the deterministic answer alone.
    pub uncertainty: Option<Uncertainty>,
}

impl Scenario {
    /// The vehicle model a run uses: `model.fidelity`, with `Auto` resolved by the train's
    /// length.
    pub fn fidelity(&self) -> Fidelity {
        match self.model.fidelity {
            Fidelity::Auto if self.vehicles.len() > AUTO_HYBRID_ABOVE_VEHICLES => Fidelity::Hybrid,
            Fidelity::Auto => Fidelity::Full,
            f => f,
        }
    }

    /// The vehicle model of the runs whose distance (and verdict) is all that is asked of them:
    /// the samples of a confidence level, the braking curve's points, the search for a braking
    /// start. `Rigid` where the train runs at hybrid or reduced fidelity (a long train, where
    /// rigid agrees with hybrid within 0.1 %, tests/rigid.rs, at a fraction of its cost);
    /// otherwise the train's own, so a short train's samples keep its wheel-slip dynamics.
    /// `model.distance_fidelity` overrides it (`Auto` resolving as for the train).
    pub fn distance_fidelity(&self) -> Fidelity {
        match (self.model.distance_fidelity, self.fidelity()) {
            (Some(Fidelity::Auto), own) => own,
            (Some(f), _) => f,
            (None, Fidelity::Hybrid | Fidelity::Reduced | Fidelity::Rigid) => Fidelity::Rigid,
            (None, own) => own,
        }
    }

    /// The run of this scenario whose distance and verdicts are all that is asked of it, at
    /// its distance fidelity ([`Scenario::distance_fidelity`]), recording only what those need
    /// ([`OutputOptions::distance_only`], no trace).
    pub fn for_distance(&self) -> Scenario {
        let mut r = self.clone();
        r.model.fidelity = self.distance_fidelity();
        r.output = OutputOptions { trace_interval_s: None, distance_only: true };
        r
    }

    /// Length of the train over couplers (m).
    pub fn train_length_m(&self) -> f64 {
        self.vehicles.iter().map(|v| v.length_m).sum()
    }

    /// Initial track position of each vehicle's centre (m; the front of the train at 0).
    pub fn vehicle_centres_m(&self) -> Vec<f64> {
        let mut front = 0.0;
        self.vehicles
            .iter()
            .map(|v| {
                let c = front - 0.5 * v.length_m;
                front -= v.length_m;
                c
            })
            .collect()
    }

    /// A scenario with the seed's defaults for a consist, speed and μ: DC notch 2, seed
    /// resistance. Handy in tests and benches.
    pub fn seed_notch(vehicles: Vec<VehicleParams>, speed_kmh: f64, mu: f64, notch: u8) -> Self {
        Self {
            vehicles,
            initial_speed_mps: kmh_to_mps(speed_kmh),
            adhesion: Adhesion::Constant(mu),
            braking: Braking {
                motor: MotorKind::Dc,
                dc: DcMotor::default(),
                ac: AcMotor::default(),
                control: Control::Notch { position: notch },
                application: Application::default(),
                air_brake: Some(AirBrake::default()),
                pneumatic: None,
                dynamic_brake: true,
            },
            track: Track::default(),
            model: ModelOptions { resistance: ResistanceForm::Seed, ..ModelOptions::default() },
            output: OutputOptions::default(),
            uncertainty: None,
        }
    }
}
