//! The lumped vehicle: one x and one v, its wheelsets' spin inertia carried as I/r² per axle,
//! quasi-static wheel spin. The reduced model ([`super::reduced`]) is a train of them; the
//! hybrid fidelity of the full model ([`super::full`]) lumps every vehicle but the locomotives.
//!
//! Quasi-static spin: the creep force on an axle balances its brake torque, `2|F_cr|·r0 = τ`,
//! up to the adhesion limit μN where the wheel slides at the sliding creep force μN.

use super::environment::Environment;
use super::forces::Sink;
use super::{Observation, WorkTerms};
use crate::engine::adhesion::AdhesionAt;
use crate::engine::contact::normalized_creep;
use crate::engine::disturbance::{self, Target};
use crate::engine::scenario::{Scenario, GRAVITY_MPS2};
use crate::engine::vehicle::VehicleParams;

/// One lumped vehicle's constants.
#[derive(Clone, Debug)]
pub struct Lumped {
    /// Place in the consist, front first (its air brake is `Environment::air[index]`).
    pub index: usize,
    /// Initial track position of the vehicle's centre (m).
    pub x0_m: f64,
    /// Mass with the wheelsets' spin inertia, I/r² per axle (kg).
    pub m_eff_kg: f64,
    /// Total mass (kg), for the grade.
    pub mass_kg: f64,
    /// Static normal load of each axle (N).
    pub n0_n: f64,
    /// Creep stiffness k of one wheel at its static load, half of `n0_n` (N): the observation
    /// inverts τ = kξ/(μN) for ξ at every step end, and the load never changes here.
    pub wheel_creep_stiffness_n: f64,
    /// Static mass on each wheelset for the Davis formula (t).
    pub w_ws_t: f64,
    /// Aerodynamic coefficient D (N·s²/m²), zero without drag.
    pub drag: f64,
    /// Wheel radius (m).
    pub r0_m: f64,
    /// Number of axles.
    pub axles: usize,
}

/// Where a lumped vehicle sits: the columns of its x and v in y and the row of v in the u block.
#[derive(Clone, Copy, Debug)]
pub struct Cols {
    /// Column of x in y.
    pub x: usize,
    /// Column of v in y.
    pub v: usize,
    /// Row of v̇ in the u block.
    pub row: usize,
}

/// What one axle of a lumped vehicle meets at speed v: μ, the adhesion cap, and the friction
/// brakes as a force at the rail.
#[derive(Clone, Copy, Debug)]
pub struct Wheel {
    /// μ under the vehicle with its partials.
    pub mu: AdhesionAt,
    /// Chapter-6 factor on the normal load (-).
    pub load_factor: f64,
    /// Chapter-6 factor on braking torques (-).
    pub torque_factor: f64,
    /// Adhesion limit μN of one axle (N).
    pub cap_n: f64,
    /// The seed's air-brake torque on one axle (N·m).
    pub air_nm: f64,
    /// The shoes' retarding force on one axle at the rail (N).
    pub shoe_n: f64,
    /// Every friction brake of one axle as a force at the rail (N) and its d/dv (N·s/m).
    pub friction_n: f64,
    /// d(friction_n)/dv (N·s/m).
    pub d_friction: f64,
    /// tanh(v/ε): how far the Coulomb-like forces (friction brakes, rolling resistance) have
    /// turned on through standstill at this speed, computed once for all three.
    pub coulomb_tanh: f64,
}

/// A dynamic brake per axle as a force at the rail (N) with its partials in v, x and one more
/// column (a reference model's y_m); zero on wagons.
#[derive(Clone, Copy, Debug, Default)]
pub struct DynamicBrake {
    /// Force at the rail (N).
    pub force_n: f64,
    /// ∂/∂v (N·s/m).
    pub d_v: f64,
    /// ∂/∂x (N/m).
    pub d_x: f64,
    /// ∂/∂y at column `extra_col` (N).
    pub d_extra: f64,
    /// The column of `d_extra`; the vehicle's x when there is none, so the Jacobian's pattern
    /// does not depend on the controller.
    pub extra_col: Option<usize>,
}

impl Lumped {
    /// Vehicle i of a scenario whose centre starts at `x0_m`.
    pub fn of(s: &Scenario, i: usize, v: &VehicleParams, x0_m: f64) -> Self {
        let n0_n = v.static_axle_load_n(GRAVITY_MPS2);
        Self {
            index: i,
            x0_m,
            m_eff_kg: v.effective_mass_kg(),
            mass_kg: v.total_mass_kg(),
            n0_n,
            wheel_creep_stiffness_n: s.model.contact.ellipse().creep_stiffness_n(0.5 * n0_n),
            w_ws_t: Environment::wheelset_mass_t(v),
            drag: Environment::drag_ns2_per_m2(s, v),
            r0_m: v.wheel_radius_m,
            axles: v.axles(),
        }
    }

    /// The seed's air-brake torque at speed v (N·m) and d/dv.
    fn air(s: &Scenario, env: &Environment, v: f64, th: f64) -> (f64, f64) {
        match &s.braking.air_brake {
            Some(ab) => {
                let (a, d) = ab.schedule(v);
                (a * th, d * th + a * (1.0 - th * th) / env.eps_coulomb_mps)
            }
            None => (0.0, 0.0),
        }
    }

    /// Shoe retarding force of one wheelset at the rail (N) and d/dv: the wheel rolls, so its
    /// tread moves at v; smoothed through standstill like the seed's torque.
    fn shoe(&self, env: &Environment, t: f64, v: f64, th: f64) -> (f64, f64) {
        let fn_n = env.shoe_normal_n(self.index, t);
        if fn_n <= 0.0 {
            return (0.0, 0.0);
        }
        let (ret, dret) = env.air[self.index].retarding_n(fn_n, v.abs());
        (ret * th, dret * v.signum() * th + ret * (1.0 - th * th) / env.eps_coulomb_mps)
    }

    /// What an axle meets at time t, displacement x and speed v.
    pub fn wheel(&self, s: &Scenario, env: &Environment, t: f64, x: f64, v: f64) -> Wheel {
        let mu = env.adhesion.at(t, self.x0_m + x, v);
        // Of the chapter-6 disturbances a lumped vehicle has counterparts for the normal load
        // (the adhesion cap), the braking torque and the couplers; creepage and primary
        // suspension have no state here.
        let ds = &s.model.disturbances;
        let load_factor = disturbance::factor(ds, Target::NormalLoad, t);
        let torque_factor = disturbance::factor(ds, Target::BrakingTorque, t);
        let th = (v / env.eps_coulomb_mps).tanh();
        let (air_nm, dair) = Self::air(s, env, v, th);
        let (shoe_n, dshoe) = self.shoe(env, t, v, th);
        Wheel {
            mu,
            load_factor,
            torque_factor,
            cap_n: mu.mu * self.n0_n * load_factor,
            air_nm,
            shoe_n,
            friction_n: air_nm / self.r0_m + shoe_n,
            d_friction: dair / self.r0_m + dshoe,
            coulomb_tanh: th,
        }
    }

    /// Whether the axles slide: the brakes ask more than adhesion gives.
    pub fn slides(w: &Wheel, dynb: &DynamicBrake) -> bool {
        (dynb.force_n + w.friction_n).abs() >= w.cap_n
    }

    /// Mass the vehicle's v row accelerates (kg): with the wheelsets' spin inertia while they
    /// roll, without it once they slide, since a locked wheel does not turn (the multibody
    /// wagon's translation then carries its bodies' masses alone; with the spin inertia a
    /// sliding empty wagon behind a locomotive stopped 0.8 % longer than the multibody one).
    pub fn translating_mass_kg(&self, w: &Wheel, dynb: &DynamicBrake) -> f64 {
        if Self::slides(w, dynb) {
            self.mass_kg
        } else {
            self.m_eff_kg
        }
    }

    /// Kinetic energy (J) at speed v: with the spin while rolling, without it while sliding.
    pub fn kinetic_energy_j(&self, v: f64, sliding: bool) -> f64 {
        0.5 * if sliding { self.mass_kg } else { self.m_eff_kg } * v * v
    }

    /// Applies the vehicle's own forces to its v row, `w` being its wheel at y's speed: every
    /// axle's creep force (carrying the brakes up to μN), rolling resistance, drag and grade;
    /// adds their power to `power` and, when asked, fills the vehicle's axles in the
    /// observation. Couplers are the caller's, at
    /// the returned [`Self::translating_mass_kg`].
    #[allow(clippy::too_many_arguments)]
    pub fn apply(
        &self,
        env: &Environment,
        t: f64,
        at: Cols,
        y: &[f64],
        w: &Wheel,
        dynb: &DynamicBrake,
        sink: &mut Sink,
        power: &mut WorkTerms,
        obs: Option<&mut Observation>,
    ) -> f64 {
        let (x, v) = (y[at.x], y[at.v]);
        let m = self.translating_mass_kg(w, dynb);
        let demand = dynb.force_n + w.friction_n;
        let cap = w.cap_n;
        let n_scaled = w.load_factor * self.n0_n;
        let sliding = Self::slides(w, dynb);
        let (f_axle, df_v, df_x, df_extra) = if !sliding {
            (demand, dynb.d_v + w.d_friction, dynb.d_x, dynb.d_extra)
        } else {
            let sg = demand.signum();
            (cap * sg, n_scaled * w.mu.d_speed * sg, n_scaled * w.mu.d_position * sg, 0.0)
        };
        let (frr, dfrr) = env.rolling.force_at_tanh(self.w_ws_t, v, env.eps_coulomb_mps, w.coulomb_tanh);
        let fd = self.drag * v * v.abs();
        let dfd = 2.0 * self.drag * v.abs();
        let k = self.axles as f64;
        sink.apply(
            &[(at.row, -1.0 / m)],
            k * (f_axle + frr) + fd,
            &[(at.v, k * (df_v + dfrr) + dfd), (at.x, k * df_x), (dynb.extra_col.unwrap_or(at.x), k * df_extra)],
        );
        // A rolling wheel's creep work is the brakes' (quasi-static spin, no micro-slip); a
        // sliding one's is the creep's.
        if sliding {
            power.creep_j += k * f_axle * v;
        } else {
            power.brakes_j += k * f_axle * v;
        }
        power.resistance_j += (k * frr + fd) * v;
        if !env.level {
            let (f, df) = env.track.force_at(self.x0_m + x, self.mass_kg, GRAVITY_MPS2);
            sink.apply(&[(at.row, -1.0 / m)], f, &[(at.x, df)]);
            power.resistance_j += f * v;
        }
        if let Some(o) = obs {
            let i = self.index;
            let fnorm = if cap > 0.0 { (demand.abs() / cap).min(1.0) } else { 0.0 };
            let xi = if fnorm >= 1.0 {
                1.0
            } else {
                creepage_for(fnorm, 0.5 * self.n0_n, self.wheel_creep_stiffness_n, w.mu.mu)
            };
            // Every axle of a lumped vehicle reads alike: the rows are cut to length once, then
            // written together in one pass (seven short fills, or two bounds checks per element,
            // cost several times the stores).
            let (dyn_nm, air_nm) = (dynb.force_n * self.r0_m, w.air_nm + w.shoe_n * self.r0_m);
            let k_ax = self.axles;
            let nc = &mut o.normalized_creep[i][..k_ax];
            let cr = &mut o.creepage[i][..k_ax];
            let load = &mut o.axle_load_n[i][..k_ax];
            let speed = &mut o.axle_speed_mps[i][..k_ax];
            let mu = &mut o.mu[i][..k_ax];
            let dt = &mut o.dynamic_torque_nm[i][..k_ax];
            let at = &mut o.air_torque_nm[i][..k_ax];
            for q in 0..k_ax {
                nc[q] = fnorm;
                cr[q] = xi;
                load[q] = self.n0_n;
                speed[q] = v;
                mu[q] = w.mu.mu;
                dt[q] = dyn_nm;
                at[q] = air_nm;
            }
            o.shoe_force_n += k * w.shoe_n.min(cap);
            if let Some(c) = o.cylinder_kpa.get_mut(i) {
                *c = env.cylinder_kpa(i, t);
            }
        }
        m
    }
}

/// Creepage that gives a normalized creep force `fnorm` on a wheel of creep stiffness `k` (see
/// [`crate::engine::contact::Ellipse::creep_stiffness_n`]) under `wheel_load`: Kalker's f
/// inverted, then τ = kξ/(μN) solved for ξ.
fn creepage_for(fnorm: f64, wheel_load: f64, k: f64, mu: f64) -> f64 {
    if fnorm <= 0.0 {
        return 0.0;
    }
    let tau = tau_for(fnorm);
    tau * mu * wheel_load / k
}

/// Kalker's τ at a normalized creep force f (f inverted by Newton's method from below: f is
/// increasing and concave on [0, 1], so the iterates rise monotonically to the root).
pub(super) fn tau_for(fnorm: f64) -> f64 {
    if fnorm <= 0.0 {
        return 0.0;
    }
    let mut tau = (fnorm / (0.75 * std::f64::consts::PI)).min(1.0);
    for _ in 0..30 {
        let (f, df) = normalized_creep(tau);
        if df <= 0.0 {
            break;
        }
        let step = (fnorm - f) / df;
        tau = (tau + step).min(1.0);
        if step.abs() < 1e-12 {
            break;
        }
    }
    tau
}
