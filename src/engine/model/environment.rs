//! What both models read the same way: the adhesion, the track, the coupler law, the
//! resistance, the contact ellipse, the low-speed smoothing, and the times their inputs jump.

use crate::engine::adhesion::Adhesion;
use crate::engine::contact::Ellipse;
use crate::engine::coupler::CouplerParams;
use crate::engine::resistance::RollingResistance;
use crate::engine::scenario::Scenario;
use crate::engine::track::Track;
use crate::engine::vehicle::VehicleParams;

/// The environment of one scenario, shared by the full and the reduced model.
#[derive(Clone, Debug)]
pub struct Environment {
    /// μ under each axle.
    pub adhesion: Adhesion,
    /// Gradient and curves.
    pub track: Track,
    /// Whether the track is level and straight everywhere (no grade or curve forces to add).
    pub level: bool,
    /// Coupler law between carbodies.
    pub coupler: CouplerParams,
    /// Rolling resistance per wheelset.
    pub rolling: RollingResistance,
    /// Hertz ellipse and Kalker coefficient of the contact.
    pub ellipse: Ellipse,
    /// Speed over which Coulomb-like forces (rolling resistance, friction brakes) change sign
    /// smoothly (m/s): a tenth of `model.low_speed_mps`.
    pub eps_coulomb_mps: f64,
    /// Times at which the rates jump: brake application, μ steps in time, disturbance switches.
    pub breakpoints: Vec<f64>,
}

impl Environment {
    /// The environment of a scenario.
    pub fn new(s: &Scenario) -> Self {
        let mut breakpoints: Vec<f64> = s.braking.application.breakpoints().to_vec();
        breakpoints.extend(s.adhesion.time_breakpoints());
        breakpoints.extend(s.model.disturbances.iter().flat_map(|d| d.switch_times_s.iter().copied()));
        Self {
            adhesion: s.adhesion.clone(),
            track: s.track.clone(),
            level: s.track.gradient_permille.iter().all(|r| r.1 == 0.0) && s.track.curves.is_empty(),
            coupler: s.model.coupler,
            rolling: s.model.resistance.rolling(),
            ellipse: s.model.contact.ellipse(),
            eps_coulomb_mps: s.model.low_speed_mps / 10.0,
            breakpoints,
        }
    }

    /// Aerodynamic coefficient D of a vehicle (N·s²/m²), zero without drag.
    pub fn drag_ns2_per_m2(s: &Scenario, v: &VehicleParams) -> f64 {
        if s.model.aero_drag {
            s.model.resistance.drag_coefficient_ns2_per_m2(v.drag_coefficient, v.frontal_area_m2)
        } else {
            0.0
        }
    }

    /// Static mass on each of a vehicle's wheelsets for the Davis formula (t).
    pub fn wheelset_mass_t(v: &VehicleParams) -> f64 {
        v.total_mass_kg() / 1000.0 / v.axles() as f64
    }
}
