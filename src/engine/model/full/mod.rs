//! The multibody longitudinal train of chapter 3 (eq 3.1–3.14).
//!
//! Per vehicle: carbody x, z, θ (eq 3.5); front and rear bogie x, z, θ (eq 3.11, 3.12); 2k
//! wheelsets with x and spin ω (eq 3.14), z tied to the rail. Vertical coordinates are
//! deviations from static equilibrium, so every spring starts at its static preload and
//! gravity drops out of the z equations (physics.md §1).
//!
//! | file | job |
//! |---|---|
//! | [`layout`] | the state vector: where each body's and controller's states sit |
//! | [`evaluate`] | the right-hand side, body by body: suspensions (eq 3.2, 3.6, 3.10), wheelsets (eq 3.13, 3.14), drag, grade, couplers (eq 3.7, 3.8) |
//! | [`contact`] | one axle's normal load, creepage, μ and Kalker creep force with partials |
//! | [`brakes`] | dynamic and air-brake torques on a wheelset's spin |
//! | [`control`] | the MRAC and PID controllers' states and commands |
//! | [`events`] | μ steps along the track as state events |
//! | [`energy`] | kinetic and elastic energy for the audit |
//! | [`system`] | the solver's and predictor's view: rates, tolerances, observation |

mod brakes;
mod contact;
mod control;
mod energy;
mod evaluate;
mod events;
mod layout;
mod system;
#[cfg(test)]
mod tests;

use super::environment::Environment;
use super::lumped::Lumped;
use super::ControllerObservation;
use super::{ObservedRates, StepEndObservation};
use crate::engine::adhesion::AdhesionAt;
use crate::engine::contact::CreepForce;
use crate::engine::control::calibration::CalibrationCurve;
use crate::engine::control::estimator::{self, Measurement};
use crate::engine::control::mrac::MracParams;
use crate::engine::control::{Arrangement, PidParams};
use crate::engine::disturbance::{self, Target};
use crate::engine::scenario::Scenario;
use crate::engine::vehicle::VehicleParams;

// Local position indices within a vehicle; velocity indices are the same, then ω.
const XC: usize = 0;
const ZC: usize = 1;
const TC: usize = 2;
const fn xb(b: usize) -> usize {
    3 + 3 * b
}
const fn zb(b: usize) -> usize {
    4 + 3 * b
}
const fn tb(b: usize) -> usize {
    5 + 3 * b
}
/// Position states of a multibody vehicle before its wheelsets: carbody and two bogies,
/// x, z and θ each; wheelset q's x follows at [`xw`], and in the rates its spin ω at
/// [`Car::om`].
const BODY_COORDS: usize = 9;
const fn xw(q: usize) -> usize {
    BODY_COORDS + q
}

/// Absolute tolerance on a wheelset's forward speed and rim speed r0·ω at rtol 1e-6 (m/s).
/// Their difference is the creep slip, a few 0.01 m/s in service.
const WHEEL_VELOCITY_ATOL: f64 = 3e-4;

/// Number of energy-audit states when enabled: brakes, resistance, creep, dampers.
const AUDIT: usize = 4;

/// One vehicle's constants and its place in the state vector.
#[derive(Clone, Debug)]
struct Car {
    p: VehicleParams,
    nws: usize,
    p_off: usize,
    u_off: usize,
    /// Initial track position of the carbody centre (m).
    x0_m: f64,
    /// Static normal load of each axle (N).
    n0_n: f64,
    /// Static mass on each wheelset for the Davis formula (t).
    w_ws_t: f64,
    /// Aerodynamic coefficient D (N·s²/m²), zero without drag.
    drag: f64,
    /// The controller commanding each axle's dynamic brake, if closed loop.
    ctrl: Vec<Option<usize>>,
    /// Under hybrid fidelity, the vehicle as one lumped body: its x and v at local index XC,
    /// none of the multibody's states.
    lumped: Option<Lumped>,
}

/// The closed-loop law every controller runs.
#[derive(Clone, Debug)]
enum Law {
    Mrac(MracParams),
    Pid(PidParams),
}

impl Law {
    /// Position-like and rate states per controller.
    fn sizes(&self) -> (usize, usize) {
        match self {
            Law::Mrac(m) => {
                use crate::engine::control::mrac::var::{POSITIONS, RATES};
                let slope_states =
                    if matches!(m.measurement, Measurement::Estimated(_)) { estimator::var::STATES } else { 0 };
                (POSITIONS, RATES + slope_states)
            }
            Law::Pid(_) => (0, 2),
        }
    }
    fn arrangement(&self) -> Arrangement {
        match self {
            Law::Mrac(m) => m.arrangement,
            Law::Pid(p) => p.arrangement,
        }
    }
}

/// One controller and its states. MRAC: positions [y_m, q₁, q₂], rates [ẏ_m, q̇₁, q̇₂, φ₁, φ₂],
/// and when it estimates S_T the estimator's filter stages, R and σ (see [`estimator`]).
/// PID: rates [∫e, filtered y_p].
#[derive(Clone, Debug)]
struct Ctrl {
    car: usize,
    /// The measured axle.
    q: usize,
    p_off: usize,
    u_off: usize,
}

/// Contact state of one axle with the partials of its creep force and normalized creep.
struct AxleContact {
    n_axle: f64,
    v: f64,
    om: f64,
    /// μ the contact works with: the peak μ under the axle at its slip velocity, with its
    /// partials in V (through the adhesion and the slip) and the position.
    mu: AdhesionAt,
    /// The peak μ under the axle (what `adhesion` gives there).
    peak_mu: f64,
    /// ∂μ/∂ω through the slip velocity.
    d_mu_d_omega: f64,
    cf: CreepForce,
    /// Columns of y: ẋ_q, ω_q, x_q, z_b, θ_b, ż_b, θ̇_b.
    cols: [usize; 7],
    d_force: [f64; 7],
    d_norm: [f64; 7],
    /// ∂N/∂(z_b, θ_b, ż_b, θ̇_b), the columns `cols[3..7]`.
    d_load: [f64; 4],
    /// The undisturbed regularized creepage ξ with ∂ξ/∂V and ∂ξ/∂ω ([`FullModel::creepage`]).
    creepage: (f64, f64, f64),
}

/// A controller's command this evaluation, with ∂u_sat/∂y as (column, value), and the contact
/// of the axle it measures, which that axle's wheelset applies instead of computing it again.
struct CtrlOut {
    ac: AxleContact,
    u_sat: f64,
    d_usat: [(usize, f64); 10],
    obs: ControllerObservation,
}

impl Car {
    /// Position states of the vehicle.
    fn np(&self) -> usize {
        if self.lumped.is_some() {
            1
        } else {
            BODY_COORDS + self.nws
        }
    }
    /// Rate states of the vehicle.
    fn nu(&self) -> usize {
        if self.lumped.is_some() {
            1
        } else {
            BODY_COORDS + 2 * self.nws
        }
    }
    fn om(&self, q: usize) -> usize {
        BODY_COORDS + self.nws + q
    }
}

/// The chapter-3 model of a scenario.
pub struct FullModel {
    cars: Vec<Car>,
    ctrls: Vec<Ctrl>,
    law: Option<Law>,
    n_pos: usize,
    n: usize,
    rate: Vec<usize>,
    audit_off: Option<usize>,
    /// The N/S_T calibration curve, when a controller estimates S_T.
    curve: Option<CalibrationCurve>,
    /// Adhesion, track, couplers, resistance, contact: what the reduced model reads too.
    env: Environment,
    scenario: Scenario,
    momentum: Vec<(usize, f64)>,
    /// What the last evaluation at a step's end observed, for the observer's reading.
    step_end: StepEndObservation,
    /// The rates of the last observation's own evaluation, for the solver's reading.
    observed: ObservedRates,
}

impl FullModel {
    /// Whether the controllers carry S_T estimator states.
    pub(super) fn estimates_slope(&self) -> bool {
        matches!(&self.law, Some(Law::Mrac(m)) if matches!(m.measurement, Measurement::Estimated(_)))
    }

    pub(super) fn v_low(&self) -> f64 {
        self.scenario.model.low_speed_mps
    }

    /// Disturbance factor on a parameter group at time t (1 without disturbances).
    pub(super) fn dist(&self, target: Target, t: f64) -> f64 {
        disturbance::factor(&self.scenario.model.disturbances, target, t)
    }
}
