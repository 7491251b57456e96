//! What both models read the same way: the adhesion, the track, the coupler law, the
//! resistance, the contact ellipse, the low-speed smoothing, and the times their inputs jump.

use crate::engine::adhesion::IndexedAdhesion;
use crate::engine::brakes::pneumatic::{Pneumatic, VehicleAir};
use crate::engine::contact::{Ellipse, FrictionLaw};
use crate::engine::coupler::CouplerParams;
use crate::engine::resistance::RollingResistance;
use crate::engine::scenario::Scenario;
use crate::engine::track::Track;
use crate::engine::vehicle::VehicleParams;

/// Air-brake onsets closer than this share one integrator breakpoint (s).
pub const AIR_ONSET_MERGE_S: f64 = 1e-3;

/// The environment of one scenario, shared by the full and the reduced model.
#[derive(Clone, Debug)]
pub struct Environment {
    /// μ under each axle, its table indexed: every model reads it under every axle (or
    /// lumped vehicle) in every evaluation.
    pub adhesion: IndexedAdhesion,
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
    /// The friction coefficient's fall with slip velocity.
    pub friction: FrictionLaw,
    /// Speed over which Coulomb-like forces (rolling resistance, friction brakes) change sign
    /// smoothly (m/s): a tenth of `model.low_speed_mps`.
    pub eps_coulomb_mps: f64,
    /// Times at which the rates jump: brake application, μ steps in time, disturbance switches,
    /// and each vehicle's air-brake onset (a kink in its cylinder pressure).
    pub breakpoints: Vec<f64>,
    /// The automatic air brake, when applied.
    pub pneumatic: Option<Pneumatic>,
    /// Each vehicle's air brake under `pneumatic`, front first (empty without it).
    pub air: Vec<VehicleAir>,
    /// From the first onset until every cylinder has settled (s): where the rates depend on
    /// time through the cylinder pressures.
    pub air_window_s: (f64, f64),
    /// The seed's low-speed air-brake torque at standstill per wheelset (N·m), when it is on.
    pub seed_air_torque_nm: Option<f64>,
}

impl Environment {
    /// The environment of a scenario.
    pub fn new(s: &Scenario) -> Self {
        let air = s.braking.pneumatic.map(|p| VehicleAir::of_train(&p, &s.vehicles)).unwrap_or_default();
        let mut air_window_s = (f64::INFINITY, f64::NEG_INFINITY);
        let onsets: Vec<f64> = air.iter().map(|a| a.onset_s).filter(|t| t.is_finite()).collect();
        if let Some(p) = &s.braking.pneumatic {
            if !onsets.is_empty() {
                air_window_s = (onsets.iter().copied().fold(f64::INFINITY, f64::min), p.settled_by_s(&onsets));
            }
        }
        let breakpoints = Self::breakpoints(s, onsets);
        Self {
            adhesion: IndexedAdhesion::new(&s.adhesion),
            track: s.track.clone(),
            level: s.track.gradient_permille.iter().all(|r| r.1 == 0.0) && s.track.curves.is_empty(),
            coupler: s.model.coupler,
            rolling: s.model.resistance.rolling(),
            ellipse: s.model.contact.ellipse(),
            friction: s.model.friction,
            eps_coulomb_mps: s.model.low_speed_mps / 10.0,
            breakpoints,
            pneumatic: s.braking.pneumatic,
            air,
            air_window_s,
            seed_air_torque_nm: s.braking.air_brake.map(|a| a.schedule(0.0).0),
        }
    }

    /// The times at which a scenario's rates jump: the brake application, μ steps in time,
    /// disturbance switches, and the air-brake `onsets` given (a kink in each cylinder's
    /// pressure). Onsets closer than [`AIR_ONSET_MERGE_S`] share one breakpoint: the kinks
    /// between them are smaller than the step the integrator could take there anyway.
    pub fn breakpoints(s: &Scenario, mut onsets: Vec<f64>) -> Vec<f64> {
        let mut breakpoints: Vec<f64> = s.braking.application.breakpoints().to_vec();
        breakpoints.extend(s.adhesion.time_breakpoints());
        breakpoints.extend(s.model.disturbances.iter().flat_map(|d| d.switch_times_s.iter().copied()));
        if s.braking.pneumatic.is_some() {
            onsets.sort_by(f64::total_cmp);
            let mut last = f64::NEG_INFINITY;
            for t in onsets {
                if t - last >= AIR_ONSET_MERGE_S {
                    breakpoints.push(t);
                    last = t;
                }
            }
        }
        breakpoints
    }

    /// Whether a train at rest with its vehicles' centres at `centres_m` (track positions) at
    /// time t stays at rest: the static holding capacity, each axle's friction brake at
    /// standstill (the seed's torque, the shoes at their static friction; a dynamic brake
    /// fades to nothing) limited by adhesion μN, against the downhill pull of the grade.
    /// Returns (capacity, pull) in N.
    pub fn holding_n(&self, vehicles: &[VehicleParams], t: f64, centres_m: &[f64]) -> (f64, f64) {
        let (mut capacity, mut pull) = (0.0, 0.0);
        for (i, (v, &x)) in vehicles.iter().zip(centres_m).enumerate() {
            let n0 = v.static_axle_load_n(crate::engine::scenario::GRAVITY_MPS2);
            let seed = self.seed_air_torque_nm.map_or(0.0, |tq| tq / v.wheel_radius_m);
            let fn_n = self.shoe_normal_n(i, t);
            let shoe = if fn_n > 0.0 { self.air[i].retarding_n(fn_n, 0.0).0 } else { 0.0 };
            for q in 0..v.axles() {
                let xq = x + v.wheelset_offset_m(q);
                let mu = self.adhesion.at(t, xq, 0.0).mu;
                capacity += (seed + shoe).min(mu * n0);
            }
            // Only the grade pulls at rest: curve resistance is a rolling resistance.
            let (gp, _) = self.track.gradient_at(x);
            pull -= v.total_mass_kg() * crate::engine::scenario::GRAVITY_MPS2 * (gp / 1000.0).atan().sin();
        }
        (capacity, pull)
    }

    /// Whether the cylinder pressures change anywhere in (t0, t1).
    pub fn air_depends_on_time(&self, t0: f64, t1: f64) -> bool {
        t1 > self.air_window_s.0 && t0 < self.air_window_s.1
    }

    /// Cylinder pressure of vehicle i at time t (kPa); zero without the pneumatic brake.
    pub fn cylinder_kpa(&self, i: usize, t: f64) -> f64 {
        match (&self.pneumatic, self.air.get(i)) {
            (Some(p), Some(a)) => p.cylinder_kpa(t, a.onset_s).0,
            _ => 0.0,
        }
    }

    /// Shoe normal force on each wheelset of vehicle i at time t (N).
    pub fn shoe_normal_n(&self, i: usize, t: f64) -> f64 {
        match (&self.pneumatic, self.air.get(i)) {
            (Some(p), Some(a)) => a.wheelset_force_n(p, t),
            _ => 0.0,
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
