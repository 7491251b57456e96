//! The lumped vehicle: one x and one v, its wheelsets' spin inertia carried as I/r² per axle,
//! quasi-static wheel spin. The reduced model ([`super::reduced`]) is a train of them; the
//! hybrid fidelity of the full model ([`super::full`]) lumps every vehicle but the locomotives.
//!
//! Quasi-static spin: the creep force on an axle balances its brake torque, `2|F_cr|·r0 = τ`,
//! up to the adhesion limit μN where the wheel locks and slides at the creep force μ(V)·N of a
//! locked wheel, the friction left at slip velocity V ([`crate::engine::contact::friction`]).
//!
//! Quasi-static pitch: each axle's N is its dynamic load, the static share plus the weight
//! transfer that the multibody vehicle's carbody and bogie pitch equations (eq 3.5, 3.9, 3.11)
//! give at rest in pitch and heave under the vehicle's deceleration, its couplers' pull at h4
//! and its axles' rail forces (see [`Lumped::loads`]). A lumped wagon therefore slides at the
//! axle the multibody one slides at first, the lightest, which is what makes the lock-up
//! verdict independent of the fidelity.

use super::environment::Environment;
use super::forces::Pass;
use super::Observation;
use crate::engine::adhesion::AdhesionAt;
use crate::engine::brakes::pneumatic::Shoe;
use crate::engine::contact::{normalized_creep, Ellipse};
use crate::engine::coupler::CouplerForce;
use crate::engine::disturbance::{self, Target};
use crate::engine::scenario::{Scenario, GRAVITY_MPS2};
use crate::engine::track::GradeCache;
use crate::engine::units::mps_to_kmh;
use crate::engine::vehicle::VehicleParams;
use std::cell::Cell;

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
    /// Static mass on each wheelset for the Davis formula (t).
    pub w_ws_t: f64,
    /// Aerodynamic coefficient D (N·s²/m²), zero without drag.
    pub drag: f64,
    /// Wheel radius (m).
    pub r0_m: f64,
    /// Number of axles.
    pub axles: usize,
    /// Each wheelset's spin inertia as a translating mass, I/r0² (kg).
    pub spin_mass_kg: f64,
    /// Each axle's weight transfer per unit of its four drivers (see [`Lumped::loads`]): the
    /// acceleration with grade a_g (kg), the carbody's drag (-), the couplers' net pull (-), and
    /// one axle's rail force (-), front axle first.
    transfer: [[f64; 4]; MAX_AXLES],
    /// Which axles were locked at the last accepted step ([`Lumped::accept`]). A locked wheel
    /// stays locked until the rail's friction at its slip velocity, μ(V)·N, can spin it up
    /// against its brakes; a rolling one locks when its brakes ask more than the peak μN. The
    /// band between the two is what falling friction means for a wheel without spin state, and
    /// holding it fixed through a step keeps the rates smooth there (switching at one
    /// threshold, the quasi-static wheel chattered between the two forces: 1,574 steps for a
    /// 20-wagon stop at μ 0.08 that takes 150 without the fall).
    locked: Cell<[bool; MAX_AXLES]>,
    /// Axles rolling at the last accepted step, and the spin energy of the axles that stopped
    /// spinning since the start (J): the energy audit's account of a wheel locking, whose
    /// spin the model drops from the kinetic energy at once ([`Lumped::spin_work_j`]).
    spin: Cell<(usize, f64)>,
}

/// Most axles a vehicle may have (`api::bounds`: 2, 4, 6 or 8).
pub const MAX_AXLES: usize = 8;

/// The net pull of a lumped vehicle's couplers on it (N, positive forward) with its partials
/// in the x and v columns of the vehicle ahead, its own, and the vehicle behind's (its own
/// columns with zero where there is no neighbour, so the Jacobian's pattern is fixed).
#[derive(Clone, Copy, Debug, Default)]
pub struct Pull {
    /// Net coupler force on the vehicle (N).
    pub force_n: f64,
    /// (column, ∂force/∂y).
    pub partials: [(usize, f64); 6],
}

impl Pull {
    /// The pull of the coupler ahead (its force, and the columns (x, v) of the vehicle ahead)
    /// and the one behind (its force, the columns of the vehicle behind) on the vehicle at
    /// `own`. A coupler's force is positive in draft and pulls the vehicle behind forward.
    pub fn new(own: Cols, ahead: Option<(CouplerForce, Cols)>, behind: Option<(CouplerForce, Cols)>) -> Self {
        let (mut f, mut p) =
            (0.0, [(own.x, 0.0), (own.v, 0.0), (own.x, 0.0), (own.v, 0.0), (own.x, 0.0), (own.v, 0.0)]);
        if let Some((cp, c)) = ahead {
            f += cp.force_n;
            p[0] = (c.x, cp.d_disp);
            p[1] = (c.v, cp.d_rate);
            p[2].1 -= cp.d_disp;
            p[3].1 -= cp.d_rate;
        }
        if let Some((cp, c)) = behind {
            f -= cp.force_n;
            p[4] = (c.x, cp.d_disp);
            p[5] = (c.v, cp.d_rate);
            p[2].1 -= cp.d_disp;
            p[3].1 -= cp.d_rate;
        }
        Self { force_n: f, partials: p }
    }
}

/// A lumped vehicle's axles under load at one (t, y): what [`Lumped::loads`] finds and
/// [`Lumped::apply`] applies.
#[derive(Clone, Copy, Debug, Default)]
pub struct Loads {
    /// Each axle's normal load with the chapter-6 load factor (N).
    pub axle_n: [f64; MAX_AXLES],
    /// Whether each axle slides: the brakes ask at least its μN.
    pub slides: [bool; MAX_AXLES],
    /// Axles that roll.
    pub rolling: usize,
    /// Mass the v row accelerates (kg): the spin inertia of the rolling axles only, since a
    /// locked wheel does not turn (with the spin inertia a sliding empty wagon behind a
    /// locomotive stopped 0.8 % longer than the multibody one).
    pub mass_kg: f64,
    /// The brakes' force at the rail of one axle (N).
    demand_n: f64,
    /// Whether the static-load estimate of the deceleration had the axles sliding.
    slides0: bool,
    /// Mass of the static-load estimate (kg).
    m0_kg: f64,
    /// Rolling resistance of one axle (N) and d/dv.
    frr: (f64, f64),
    /// Drag (N) and d/dv.
    drag: (f64, f64),
    /// Grade and curves (N) and d/dx.
    grade: (f64, f64),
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

/// What a lumped vehicle's forces read at one (t, y): the wheel it meets, its dynamic brake,
/// its couplers' net pull and its axles' loads.
#[derive(Clone, Copy)]
pub struct Meeting<'a> {
    /// The wheel–rail conditions and friction brakes.
    pub wheel: &'a Wheel,
    /// The dynamic brake (none on a wagon).
    pub dynb: &'a DynamicBrake,
    /// The couplers' net pull.
    pub pull: &'a Pull,
    /// The axles' loads under that pull ([`Lumped::loads`]).
    pub loads: &'a Loads,
}

/// What one axle of a lumped vehicle meets at speed v: μ, the adhesion cap, and the friction
/// brakes as a force at the rail.
#[derive(Clone, Copy, Debug, Default)]
pub struct Wheel {
    /// μ under the vehicle with its partials.
    pub mu: AdhesionAt,
    /// Chapter-6 factor on the normal load (-).
    pub load_factor: f64,
    /// Chapter-6 factor on braking torques (-).
    pub torque_factor: f64,
    /// Adhesion limit μN of one axle (N), the peak μ's: what its brakes must exceed to lock it.
    pub cap_n: f64,
    /// μ of a locked wheel, the peak μ at the slip velocity V (falling friction), with its
    /// partials: what a sliding axle brakes with.
    pub kinetic: AdhesionAt,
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
    /// The grade and curves' force on the vehicle there (N) and its d/dx (N/m), zero on level
    /// track: looked up once for the static estimate that the rigid model asks three times
    /// per evaluation of a locomotive.
    pub grade: (f64, f64),
    /// The vehicle's brake cylinder pressure (kPa), zero without the pneumatic brake.
    pub cylinder_kpa: f64,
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

/// A lumped vehicle's forces at its static axle loads ([`Lumped::estimate`]).
#[derive(Clone, Copy, Debug)]
struct StaticEstimate {
    /// The brakes' force at the rail of one axle (N).
    demand: f64,
    /// Whether the axles slide at their static loads.
    slides0: bool,
    /// Rolling resistance of one axle (N) and d/dv.
    frr: (f64, f64),
    /// Drag (N) and d/dv.
    drag: (f64, f64),
    /// Grade and curves (N) and d/dx.
    grade: (f64, f64),
    /// One axle's rail force at its static load (N).
    f0: f64,
    /// Mass accelerated (kg).
    m0: f64,
    /// Spin inertia of one axle as a mass, zero when the axles slide (kg).
    spin0: f64,
}

impl Lumped {
    /// Vehicle i of a scenario whose centre starts at `x0_m`.
    pub fn of(s: &Scenario, i: usize, v: &VehicleParams, x0_m: f64) -> Self {
        let n0_n = v.static_axle_load_n(GRAVITY_MPS2);
        Self {
            spin_mass_kg: v.wheelset_inertia_kgm2 / (v.wheel_radius_m * v.wheel_radius_m),
            transfer: Self::transfer(v),
            locked: Cell::new([false; MAX_AXLES]),
            spin: Cell::new((v.axles(), 0.0)),
            index: i,
            x0_m,
            m_eff_kg: v.effective_mass_kg(),
            mass_kg: v.total_mass_kg(),
            n0_n,
            w_ws_t: Environment::wheelset_mass_t(v),
            drag: Environment::drag_ns2_per_m2(s, v),
            r0_m: v.wheel_radius_m,
            axles: v.axles(),
        }
    }

    /// Weight transfer coefficients of each axle (see [`Lumped::loads`]).
    ///
    /// With every body at the vehicle's acceleration a and at rest in heave and pitch, the
    /// carbody's pitch (eq 3.5: secondary forces at h1 below its centre, couplers at h4, the
    /// bogies' reactions at ±l1) moves `ΔU = [−h1(m_c·a_g + F_drag) + (h1 − h4)·F_pull]/(2l1)`
    /// onto the front bogie and off the rear one; each bogie's pitch (eq 3.9, 3.11: the
    /// secondary force at h2 above its centre, the primary forces at h3 below, reactions at
    /// the axle levers λ_j) gives the moment
    /// `M = [h2·m_b + (h2 + h3)·k·m_w]·a_g − (h2 + h3)·k·F_rail` over its k axles, spread like
    /// the equal primary springs spread it, `ΔN_j = ±ΔU/k + λ_j·M/Σλ²`. a_g is the
    /// acceleration with the grade's share per kilogram (the grade acts at every body's centre
    /// like its inertia), F_rail one axle's rail force, negative while braking.
    fn transfer(v: &VehicleParams) -> [[f64; 4]; MAX_AXLES] {
        let kb = v.axles_per_bogie;
        let k = kb as f64;
        let (mc, mb, mw) = (v.carbody_mass_kg, v.bogie_mass_kg, v.wheelset_mass_kg);
        let (l1, h1, h2, h3, h4) = (
            v.bogie_half_spacing_m,
            v.secondary_height_m,
            v.bogie_secondary_height_m,
            v.primary_height_m,
            v.coupler_height_m,
        );
        let lam2: f64 = (0..kb).map(|j| v.axle_lever_m(j).powi(2)).sum();
        let mut t = [[0.0; 4]; MAX_AXLES];
        for (q, row) in t.iter_mut().enumerate().take(v.axles().min(MAX_AXLES)) {
            let (side, j) = if q < kb { (1.0, q) } else { (-1.0, q - kb) };
            let cu = if l1 > 0.0 { side / (2.0 * l1 * k) } else { 0.0 };
            let cb = if lam2 > 0.0 { v.axle_lever_m(j) / lam2 } else { 0.0 };
            *row = [-h1 * mc * cu + cb * (h2 * mb + (h2 + h3) * k * mw), -h1 * cu, (h1 - h4) * cu, -cb * (h2 + h3) * k];
        }
        t
    }

    /// The vehicle's forces at its static axle loads, at displacement x and speed v meeting
    /// `w` and `dynb`: what [`Lumped::loads`] takes the deceleration from.
    // Always inlined: called once per vehicle per evaluation, and out of line its result (a
    // dozen fields) goes through memory. LLVM stopped inlining it by itself once its callers'
    // code moved in issue 29, and `#[inline]` did not bring it back (3 % more instructions on
    // the rigid model's sampling of examples/requests/airbrake-50-uncertain.json).
    #[inline(always)]
    fn estimate(&self, env: &Environment, v: f64, w: &Wheel, dynb: &DynamicBrake) -> StaticEstimate {
        let demand = dynb.force_n + w.friction_n;
        let slides0 = self.slides(w, dynb);
        let frr = env.rolling.force_at_tanh(self.w_ws_t, v, env.eps_coulomb_mps, w.coulomb_tanh);
        let drag = (self.drag * v * v.abs(), 2.0 * self.drag * v.abs());
        let grade = w.grade;
        let f0 = if slides0 { self.static_cap_n(w) * demand.signum() } else { demand } + frr.0;
        let (m0, spin0) = if slides0 { (self.mass_kg, 0.0) } else { (self.m_eff_kg, self.spin_mass_kg) };
        StaticEstimate { demand, slides0, frr, drag, grade, f0, m0, spin0 }
    }

    /// The couplers' net pull that gives this vehicle the acceleration `accel_mps2` at its
    /// static axle loads (x, v, `w` and `dynb` as in [`Lumped::loads`]): a quasi-static
    /// train's, where every vehicle moves with the others. No partials (the couplers carry no
    /// state there).
    #[allow(clippy::too_many_arguments)]
    #[inline]
    pub fn quasi_static_pull(
        &self,
        env: &Environment,
        v: f64,
        w: &Wheel,
        dynb: &DynamicBrake,
        accel_mps2: f64,
        own: Cols,
    ) -> Pull {
        let e = self.estimate(env, v, w, dynb);
        let force_n = e.m0 * accel_mps2 + self.axles as f64 * e.f0 + e.drag.0 + e.grade.0;
        Pull { force_n, partials: [(own.x, 0.0), (own.v, 0.0), (own.x, 0.0), (own.v, 0.0), (own.x, 0.0), (own.v, 0.0)] }
    }

    /// The vehicle's retarding force at its static axle loads (N) and the mass it accelerates
    /// then (kg).
    pub fn static_force(&self, env: &Environment, v: f64, w: &Wheel, dynb: &DynamicBrake) -> (f64, f64) {
        let e = self.estimate(env, v, w, dynb);
        (self.axles as f64 * e.f0 + e.drag.0 + e.grade.0, e.m0)
    }

    /// The axles' dynamic loads and which slide, at displacement x and speed v, `w`
    /// and `dynb` being what they meet and `pull` the couplers' net force.
    ///
    /// The weight transfer needs the deceleration, which needs the rail forces, which need the
    /// loads where axles slide: the deceleration is taken from the rail forces at the static
    /// loads (exact while every axle rolls or every one slides, since the transfers sum to
    /// zero), then each axle's load follows from it ([`Lumped::transfer`]).
    #[inline(always)]
    pub fn loads(&self, env: &Environment, v: f64, w: &Wheel, dynb: &DynamicBrake, pull: &Pull) -> Loads {
        let StaticEstimate { demand, slides0, frr, drag, grade, f0, m0, spin0 } = self.estimate(env, v, w, dynb);
        let drivers = self.transfer_drivers(pull.force_n, f0, drag.0, grade.0, m0, spin0);
        let (mut axle_n, mut slides, mut rolling) = ([0.0; MAX_AXLES], [false; MAX_AXLES], 0);
        let n = self.axles.min(MAX_AXLES);
        let locked = self.locked.get();
        for (((c, load), slide), was) in self.transfer[..n].iter().zip(&mut axle_n).zip(&mut slides).zip(&locked) {
            *load = self.axle_load_n(c, &drivers, w.load_factor);
            *slide = demand.abs() >= if *was { w.kinetic.mu } else { w.mu.mu } * *load;
            rolling += usize::from(!*slide);
        }
        Loads {
            axle_n,
            slides,
            rolling,
            mass_kg: self.mass_kg + self.spin_mass_kg * rolling as f64,
            demand_n: demand,
            slides0,
            m0_kg: m0,
            frr,
            drag,
            grade,
        }
    }

    /// What moves load between the axles ([`Lumped::transfer`]'s columns) under the couplers'
    /// net `pull_n`, the static estimate's rail force per axle `f0_n`, `drag_n` and `grade_n`,
    /// with `m0_kg` accelerated and `spin0_kg` of spin mass per axle: the deceleration taken
    /// from the rail forces at the static loads, with the grade's share per kilogram.
    #[inline(always)]
    fn transfer_drivers(
        &self,
        pull_n: f64,
        f0_n: f64,
        drag_n: f64,
        grade_n: f64,
        m0_kg: f64,
        spin0_kg: f64,
    ) -> [f64; 4] {
        let a0 = (pull_n - self.axles as f64 * f0_n - drag_n - grade_n) / m0_kg;
        [a0 + grade_n / self.mass_kg, drag_n, pull_n, -f0_n - spin0_kg * a0]
    }

    /// One axle's load (N) from its row `c` of [`Lumped::transfer`] and the `drivers`, times
    /// the chapter-6 `load_factor`. No lift-off in the model (physics.md §1): a load cannot
    /// turn negative.
    #[inline(always)]
    fn axle_load_n(&self, c: &[f64; 4], drivers: &[f64; 4], load_factor: f64) -> f64 {
        let dn = c[0] * drivers[0] + c[1] * drivers[1] + c[2] * drivers[2] + c[3] * drivers[3];
        (load_factor * (self.n0_n + dn)).max(0.0)
    }

    /// The seed's air-brake torque at speed v (N·m) and d/dv, `th` being tanh(v/ε).
    pub fn air(s: &Scenario, env: &Environment, v: f64, th: f64) -> (f64, f64) {
        match &s.braking.air_brake {
            Some(ab) => {
                let (a, d) = ab.schedule(v);
                (a * th, d * th + a * (1.0 - th * th) / env.eps_coulomb_mps)
            }
            None => (0.0, 0.0),
        }
    }

    /// Shoe retarding force of one wheelset at the rail (N) and d/dv under shoe normal force
    /// `fn_n` (N): the wheel rolls, so its tread moves at v; smoothed through standstill like
    /// the seed's torque.
    fn shoe(&self, env: &Environment, fn_n: f64, v: f64, th: f64) -> (f64, f64) {
        if fn_n <= 0.0 {
            return (0.0, 0.0);
        }
        let (ret, dret) = env.air[self.index].retarding_n(fn_n, v.abs());
        (ret * th, dret * v.signum() * th + ret * (1.0 - th * th) / env.eps_coulomb_mps)
    }

    /// What an axle meets at time t, displacement x and speed v.
    #[inline(always)]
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
        // The shoes' normal force as [`Environment::shoe_normal_n`] finds it, from the cylinder
        // pressure the observation reports too (its exponential, once).
        let cylinder_kpa = env.cylinder_kpa(self.index, t);
        let fn_n = match (&env.pneumatic, env.air.get(self.index)) {
            (Some(_), Some(a)) => a.force_per_kpa_n * cylinder_kpa,
            _ => 0.0,
        };
        let (shoe_n, dshoe) = self.shoe(env, fn_n, v, th);
        // Only a locked axle reads the kinetic μ (its exponential was a tenth of a rigid stop).
        let kinetic = if self.locked.get().iter().any(|&l| l) {
            let (ratio, d_ratio) = env.friction.ratio(v);
            AdhesionAt {
                mu: mu.mu * ratio,
                d_position: mu.d_position * ratio,
                d_speed: mu.d_speed * ratio + mu.mu * d_ratio,
            }
        } else {
            mu
        };
        Wheel {
            mu,
            kinetic,
            load_factor,
            torque_factor,
            cap_n: mu.mu * self.n0_n * load_factor,
            air_nm,
            shoe_n,
            friction_n: air_nm / self.r0_m + shoe_n,
            d_friction: dair / self.r0_m + dshoe,
            coulomb_tanh: th,
            grade: if env.level { (0.0, 0.0) } else { env.track.force_at(self.x0_m + x, self.mass_kg, GRAVITY_MPS2) },
            cylinder_kpa,
        }
    }

    /// Whether the axles slide at their static loads: the brakes ask more than adhesion gives,
    /// the peak μN where the front axle rolled at the last accepted step, μ(V)·N where it was
    /// locked.
    pub fn slides(&self, w: &Wheel, dynb: &DynamicBrake) -> bool {
        (dynb.force_n + w.friction_n).abs() >= self.static_cap_n(w)
    }

    /// The μ of the axles at their static loads: a locked wheel's where the front axle was
    /// locked at the last accepted step, the peak's where it rolled.
    fn static_mu<'w>(&self, w: &'w Wheel) -> &'w AdhesionAt {
        if self.locked.get()[0] {
            &w.kinetic
        } else {
            &w.mu
        }
    }

    /// μN at one axle's static load under [`Lumped::static_mu`] (N): [`Wheel::cap_n`] where
    /// the front axle rolled.
    fn static_cap_n(&self, w: &Wheel) -> f64 {
        self.static_mu(w).mu * self.n0_n * w.load_factor
    }

    /// Takes the accepted step's observation `o` as the axles' lock state for the next step:
    /// an axle reported at its adhesion limit (normalized creep 1) is locked.
    /// Whether any axle changed.
    pub fn accept(&self, o: &Observation) -> bool {
        self.spin.set((Self::rolling_in(o, self.index), self.spin_work_j(o)));
        let mut locked = [false; MAX_AXLES];
        if let Some(nc) = o.normalized_creep.get(self.index) {
            for (l, &f) in locked.iter_mut().zip(nc) {
                *l = f >= 1.0;
            }
        }
        locked != self.locked.replace(locked)
    }

    /// Every axle rolling, as at the brake request.
    pub fn reset(&self) {
        self.locked.set([false; MAX_AXLES]);
        self.spin.set((self.axles, 0.0));
    }

    /// The spin energy (J) of the axles that stopped spinning from the start to observation
    /// `o`, net of those that spun up again. A lumped axle has no spin state: when it locks, its
    /// ½·(I/r0²)·v² leaves the kinetic energy ([`Lumped::kinetic_energy_j`]) between two
    /// observations, where a real wheel's brake shoe takes it in the moment the wheel stops; a
    /// wheel that rolls again gets its spin back the same way, from nothing the model counts.
    /// The audit counts it as brake work, at the speed of the observation that first sees the
    /// change (the change happened within the step before, a step's change of speed earlier).
    pub fn spin_work_j(&self, o: &Observation) -> f64 {
        let (before, work) = self.spin.get();
        let now = Self::rolling_in(o, self.index);
        let v = o.axle_speed_mps.get(self.index).and_then(|s| s.first()).copied().unwrap_or(0.0);
        work + 0.5 * self.spin_mass_kg * (before as f64 - now as f64) * v * v
    }

    /// Kinetic energy (J) at speed v with `rolling` of its axles spinning.
    pub fn kinetic_energy_j(&self, v: f64, rolling: usize) -> f64 {
        0.5 * (self.mass_kg + self.spin_mass_kg * rolling as f64) * v * v
    }

    /// Axles of vehicle i that roll, as its observation reads them (normalized creep below 1).
    pub fn rolling_in(o: &Observation, i: usize) -> usize {
        o.normalized_creep[i].iter().filter(|&&f| f < 1.0).count()
    }

    /// The vehicle's own forces, `w` being its wheel there and `ld` its axles'
    /// [`Lumped::loads`] under the couplers' `pull`: every axle's creep force (carrying the
    /// brakes up to its μN), rolling resistance and drag, and apart from them the grade and
    /// curves, each with its partials in y (`at` its columns). Couplers are the caller's.
    #[inline(always)]
    pub fn force(
        &self,
        env: &Environment,
        at: Cols,
        w: &Wheel,
        dynb: &DynamicBrake,
        pull: &Pull,
        ld: &Loads,
    ) -> VehicleForce {
        self.force_with(env, at, w, dynb, pull, ld, true)
    }

    /// [`Lumped::force`], its partials zero unless `partials`: a pass without a Jacobian (most
    /// of a hybrid stop's) needs the forces only. The forces are the same expressions
    /// either way. Always inlined, so that each call's constant `partials` removes the code it
    /// turns off.
    #[allow(clippy::too_many_arguments)]
    #[inline(always)]
    fn force_with(
        &self,
        env: &Environment,
        at: Cols,
        w: &Wheel,
        dynb: &DynamicBrake,
        pull: &Pull,
        ld: &Loads,
        partials: bool,
    ) -> VehicleForce {
        let demand = ld.demand_n;
        let sg = demand.signum();
        let k = self.axles as f64;
        let n_ax = self.axles.min(MAX_AXLES);
        // Sums over the sliding axles of their μ·N, its partials, and their transfer
        // coefficients weighted by μ. An axle locked at the last accepted step slides at a
        // locked wheel's μ(V); one that reached its limit since brakes at the peak μ until the
        // step is accepted and it locks (the force stays continuous inside a step).
        let locked = self.locked.get();
        let (mut n_slide, mut mu_n, mut dmu_n, mut coef) = (0.0, 0.0, [0.0; 2], [0.0; 4]);
        for q in (0..n_ax).filter(|&q| ld.slides[q]) {
            let mu = if locked[q] { &w.kinetic } else { &w.mu };
            let n = ld.axle_n[q];
            n_slide += n;
            mu_n += mu.mu * n;
            dmu_n[0] += mu.d_speed * n;
            dmu_n[1] += mu.d_position * n;
            if n <= 0.0 {
                // Unloaded (the no-lift-off floor): its load does not follow the transfer.
                continue;
            }
            for (c, t) in coef.iter_mut().zip(&self.transfer[q]) {
                *c += mu.mu * t;
            }
        }
        let rolling = ld.rolling as f64;
        let f_slide = sg * mu_n;
        let (frr, dfrr) = ld.frr;
        let (fd, dfd) = ld.drag;
        let f_total = rolling * demand + f_slide + k * frr + fd;
        // Partials over [v, x, extra, the pull's six columns]. The deceleration's estimate a0
        // and the drivers of the transfer are linear in the rail force at static load f0.
        let d_demand = [dynb.d_v + w.d_friction, dynb.d_x, dynb.d_extra];
        let n_scaled = w.load_factor * self.n0_n;
        let d_f0 = if ld.slides0 {
            let mu0 = self.static_mu(w);
            [n_scaled * mu0.d_speed * sg + dfrr, n_scaled * mu0.d_position * sg, 0.0]
        } else {
            [d_demand[0] + dfrr, d_demand[1], d_demand[2]]
        };
        let mut d = [0.0; 9];
        if partials {
            d[0] = rolling * d_demand[0] + sg * dmu_n[0] + k * dfrr + dfd;
            d[1] = rolling * d_demand[1] + sg * dmu_n[1];
            d[2] = rolling * d_demand[2];
        }
        if partials && n_slide > 0.0 {
            let dgrade = ld.grade.1;
            let spin0 = if ld.slides0 { 0.0 } else { self.spin_mass_kg };
            let mut da0 = [0.0; 9];
            da0[0] = (-k * d_f0[0] - dfd) / ld.m0_kg;
            da0[1] = (-k * d_f0[1] - dgrade) / ld.m0_kg;
            da0[2] = -k * d_f0[2] / ld.m0_kg;
            for (a, p) in da0[3..].iter_mut().zip(&pull.partials) {
                *a = p.1 / ld.m0_kg;
            }
            let scale = sg * w.load_factor;
            for (c, (dc, &da)) in d.iter_mut().zip(&da0).enumerate() {
                let d_ag = da + if c == 1 { dgrade / self.mass_kg } else { 0.0 };
                let d_drag = if c == 0 { dfd } else { 0.0 };
                let d_pull = if c >= 3 { pull.partials[c - 3].1 } else { 0.0 };
                let d_rail = -(if c < 3 { d_f0[c] } else { 0.0 }) - spin0 * da;
                *dc += scale * (coef[0] * d_ag + coef[1] * d_drag + coef[2] * d_pull + coef[3] * d_rail);
            }
        }
        let p = &pull.partials;
        let (grade_n, d_grade) = if env.level { (0.0, 0.0) } else { ld.grade };
        VehicleForce {
            rail_n: f_total,
            rail_partials: [
                (at.v, d[0]),
                (at.x, d[1]),
                (dynb.extra_col.unwrap_or(at.x), d[2]),
                (p[0].0, d[3]),
                (p[1].0, d[4]),
                (p[2].0, d[5]),
                (p[3].0, d[6]),
                (p[4].0, d[7]),
                (p[5].0, d[8]),
            ],
            grade_n,
            d_grade,
            brakes_n: rolling * demand,
            creep_n: f_slide,
            resistance_n: k * frr + fd,
        }
    }

    /// Applies the vehicle's own forces ([`Lumped::force`]) to its v row at
    /// [`Loads::mass_kg`], adds their power to the pass's and, when asked, fills the vehicle's
    /// axles in the observation. Couplers are the caller's.
    pub fn apply(&self, env: &Environment, at: Cols, y: &[f64], meets: Meeting, pass: &mut Pass) {
        let Meeting { wheel: w, dynb, pull, loads: ld } = meets;
        let v = y[at.v];
        let m = ld.mass_kg;
        let f = if pass.sink.jac.is_some() {
            self.force_with(env, at, w, dynb, pull, ld, true)
        } else {
            self.force_with(env, at, w, dynb, pull, ld, false)
        };
        let Pass { sink, power, .. } = pass;
        sink.apply(&[(at.row, -1.0 / m)], f.rail_n, &f.rail_partials);
        // A rolling wheel's creep work is the brakes' (quasi-static spin, no micro-slip); a
        // sliding one's is the creep's.
        power.creep_j += f.creep_n * v;
        power.brakes_j += f.brakes_n * v;
        power.resistance_j += f.resistance_n * v;
        if !env.level {
            sink.apply(&[(at.row, -1.0 / m)], f.grade_n, &[(at.x, f.d_grade)]);
            power.resistance_j += f.grade_n * v;
        }
        let t = pass.t;
        if let Some(o) = pass.obs() {
            self.observe_axles(env, t, v, meets, Creepage::Kalker, o);
        }
    }

    /// Fills the vehicle's axles, its share of the shoe force and its cylinder pressure in the
    /// observation, at time t and speed v meeting what `meets` says (found at t: the cylinder
    /// pressure is its wheel's), the rolling axles' creepage as `creepage` says.
    pub fn observe_axles(
        &self,
        env: &Environment,
        t: f64,
        v: f64,
        meets: Meeting,
        creepage: Creepage,
        o: &mut Observation,
    ) {
        let Meeting { wheel: w, dynb, loads: ld, .. } = meets;
        let n_ax = self.axles.min(MAX_AXLES);
        let demand = ld.demand_n;
        let i = self.index;
        let shared = Shared {
            speed_mps: v,
            mu: w.mu.mu,
            dynamic_nm: dynb.force_n * self.r0_m,
            air_nm: w.air_nm + w.shoe_n * self.r0_m,
            shoe_n: w.shoe_n,
        };
        self.write_rows(o, n_ax, shared, |q| {
            let load = ld.axle_n[q];
            let fnorm = if ld.slides[q] { 1.0 } else { demand.abs() / (w.mu.mu * load) };
            let cr = if fnorm >= 1.0 {
                1.0
            } else if !creepage.read(0.5 * load, w.mu.mu, &env.ellipse) {
                0.0
            } else {
                creepage_for(fnorm, 0.5 * load, &env.ellipse, w.mu.mu)
            };
            (fnorm, cr, load)
        });
        debug_assert_eq!(w.cylinder_kpa.to_bits(), env.cylinder_kpa(i, t).to_bits(), "the wheel is at t");
        if let Some(c) = o.cylinder_kpa.get_mut(i) {
            *c = w.cylinder_kpa;
        }
    }
}

/// What all of one lumped vehicle's axles report alike in an observation ([`Lumped::write_rows`]).
#[derive(Clone, Copy, Debug)]
struct Shared {
    speed_mps: f64,
    mu: f64,
    /// Dynamic-brake torque per axle (N·m).
    dynamic_nm: f64,
    /// Air-brake torque per axle (N·m).
    air_nm: f64,
    /// Each shoe's retarding force at the tread (N).
    shoe_n: f64,
}

impl Lumped {
    /// Its first `n` axles' rows of `o`: each axle's normalized creep, creepage and load from
    /// `axle(q)`, the rest from `shared`; its shoes' force at the treads (each up to its axle's
    /// μN) added to the train's. The one writer of a lumped vehicle's rows, for the general
    /// observation and the rigid group's rolling one.
    #[inline(always)]
    fn write_rows(&self, o: &mut Observation, n: usize, shared: Shared, axle: impl Fn(usize) -> (f64, f64, f64)) {
        let i = self.index;
        let nc = &mut o.normalized_creep[i][..n];
        let cr = &mut o.creepage[i][..n];
        let loads = &mut o.axle_load_n[i][..n];
        let speed = &mut o.axle_speed_mps[i][..n];
        let mus = &mut o.mu[i][..n];
        let dt = &mut o.dynamic_torque_nm[i][..n];
        let at = &mut o.air_torque_nm[i][..n];
        let mut shoe = 0.0;
        for q in 0..n {
            let (fnorm, creepage, load) = axle(q);
            nc[q] = fnorm;
            cr[q] = creepage;
            loads[q] = load;
            speed[q] = shared.speed_mps;
            mus[q] = shared.mu;
            dt[q] = shared.dynamic_nm;
            at[q] = shared.air_nm;
            shoe += shared.shoe_n.min(shared.mu * load);
        }
        o.shoe_force_n += shoe;
    }
}

/// What every composition-shoed wagon meets alike at one observed (t, v), computed once per
/// observation instead of once per wagon ([`Lumped::observe_rolling`]).
#[derive(Clone, Copy, Debug)]
pub struct Alike {
    /// The observed time (s).
    pub t_s: f64,
    /// μ under every wagon, where the adhesion does not depend on position.
    pub mu: Option<AdhesionAt>,
    /// Chapter-6 factor on the normal load (-).
    pub load_factor: f64,
    /// tanh(v/ε) ([`Wheel::coulomb_tanh`]).
    pub coulomb_tanh: f64,
    /// The seed's air-brake torque on one axle (N·m).
    pub air_nm: f64,
    /// Composition shoes' friction μ_s(v) before each wagon's friction factor (-).
    pub shoe_mu: f64,
}

impl Alike {
    /// What the wagons meet at time t and speed v.
    pub fn at(s: &Scenario, env: &Environment, t: f64, v: f64) -> Self {
        let th = (v / env.eps_coulomb_mps).tanh();
        Self {
            t_s: t,
            mu: (!env.adhesion.model().depends_on_position()).then(|| env.adhesion.at(t, 0.0, v)),
            load_factor: disturbance::factor(&s.model.disturbances, Target::NormalLoad, t),
            coulomb_tanh: th,
            air_nm: Lumped::air(s, env, v, th).0,
            shoe_mu: Shoe::Composition.friction(mps_to_kmh(v.abs()), 0.0).0,
        }
    }
}

/// A rolling wagon's share of an observation ([`Lumped::observe_rolling`]).
#[derive(Clone, Copy, Debug)]
pub struct RollingShare {
    /// Its rail forces and resistance ([`VehicleForce::rail_n`]) (N).
    pub rail_n: f64,
    /// Grade and curves ([`VehicleForce::grade_n`]) (N).
    pub grade_n: f64,
    /// The mass its acceleration moves, spin inertia included (kg).
    pub mass_kg: f64,
}

/// One axle's dynamic load as an affine function of what changes between observations of a
/// rolling vehicle whose static estimate rolls ([`Lumped::load_terms`]): the load factor
/// times n0 + a·`per_accel_kg` + G·`per_grade` + D·`per_drag` + f0·`per_rail`, a the train's
/// acceleration, G its grade force, D its drag and f0 one axle's rail force (the brakes' demand
/// plus rolling resistance) (N).
#[derive(Clone, Copy, Debug)]
pub struct LoadTerms {
    /// Static load n0 (N).
    pub n0_n: f64,
    /// Per m/s² of the train's acceleration (kg).
    pub per_accel_kg: f64,
    /// Per newton of grade force (-).
    pub per_grade: f64,
    /// Per newton of drag (-).
    pub per_drag: f64,
    /// Per newton of one axle's rail force (-).
    pub per_rail: f64,
}

/// What a rolling wagon of the rigid group meets at one observed step
/// ([`Lumped::rolling_at`]): everything its observation's rows are written from.
#[derive(Clone, Copy, Debug)]
pub struct Rolling {
    /// Its brake cylinder pressure (kPa).
    pub cylinder_kpa: f64,
    /// Each shoe's retarding force at the tread (N).
    pub shoe_n: f64,
    /// μ under it.
    pub mu: AdhesionAt,
    /// The brakes' demand on each axle (N).
    pub demand_n: f64,
    /// Each axle's dynamic load (N).
    pub axle_n: [f64; MAX_AXLES],
    /// Rolling resistance of one axle (N).
    pub frr_n: f64,
    /// Aerodynamic drag (N).
    pub drag_n: f64,
    /// Grade and curves (N).
    pub grade_n: f64,
}

impl Lumped {
    /// Its axles' [`LoadTerms`]: [`Lumped::transfer_drivers`] with the pull that gives it the
    /// train's acceleration a (m0·a + k·f0 + D + G, so that its a0 is a) written out.
    pub fn load_terms(&self) -> impl Iterator<Item = LoadTerms> + '_ {
        let (k, m0, spin0) = (self.axles as f64, self.m_eff_kg, self.spin_mass_kg);
        self.transfer[..self.axles.min(MAX_AXLES)].iter().map(move |c| LoadTerms {
            n0_n: self.n0_n,
            per_accel_kg: c[0] + c[2] * m0 - c[3] * spin0,
            per_grade: c[0] / self.mass_kg + c[2],
            per_drag: c[1] + c[2],
            per_rail: c[2] * k - c[3],
        })
    }

    /// A composition-shoed wagon without a dynamic brake at the train's acceleration
    /// `accel_mps2`, its cylinder at `cylinder_kpa`, as [`Lumped::wheel`],
    /// [`Lumped::quasi_static_pull`] and [`Lumped::loads`] would find it, to the bit, but with
    /// only what a rolling wagon needs: none of the partials, the static estimate once, what
    /// the wagons share from `alike` (and the grade from the wagon before, `grade_cache`).
    /// None where an axle's demand reaches `margin` times its μN (1 for the limit itself), or
    /// an axle is locked, or the shoes are not composition: those take the general path.
    // Always inlined: called for every wagon at every observation, and out of line its nine
    // arguments and its result went through memory (2 % of a 100-car rigid stop's
    // instructions).
    #[allow(clippy::too_many_arguments)]
    #[inline(always)]
    pub fn rolling_at(
        &self,
        env: &Environment,
        alike: &Alike,
        grade_cache: &mut GradeCache,
        cylinder_kpa: f64,
        x: f64,
        v: f64,
        accel_mps2: f64,
        margin: f64,
    ) -> Option<Rolling> {
        let i = self.index;
        if self.locked.get().iter().any(|&l| l) {
            return None;
        }
        let fn_n = match env.air.get(i) {
            Some(a) if env.pneumatic.is_some() => {
                if a.shoe != Shoe::Composition {
                    return None;
                }
                a.force_per_kpa_n * cylinder_kpa
            }
            _ => 0.0,
        };
        let th = alike.coulomb_tanh;
        let shoe_n = if fn_n <= 0.0 { 0.0 } else { env.air[i].friction_factor * alike.shoe_mu * fn_n * th };
        let mu = match alike.mu {
            Some(mu) => mu,
            None => env.adhesion.at(alike.t_s, self.x0_m + x, v),
        };
        let lf = alike.load_factor;
        let friction_n = alike.air_nm / self.r0_m + shoe_n;
        // A wagon's dynamic brake is a zero force_n: added as the general path adds it, so
        // that a zero demand keeps its sign.
        let demand = DynamicBrake::default().force_n + friction_n;
        let static_cap = mu.mu * self.n0_n * lf;
        let slides0 = demand.abs() >= static_cap;
        let frr = env.rolling.force_at_tanh(self.w_ws_t, v, env.eps_coulomb_mps, th).0;
        let drag = self.drag * v * v.abs();
        let grade = if env.level {
            0.0
        } else {
            env.track.force_at_cached(self.x0_m + x, self.mass_kg, GRAVITY_MPS2, grade_cache).0
        };
        let f0 = if slides0 { static_cap * demand.signum() } else { demand } + frr;
        let (m0, spin0) = if slides0 { (self.mass_kg, 0.0) } else { (self.m_eff_kg, self.spin_mass_kg) };
        let k = self.axles as f64;
        let pull = m0 * accel_mps2 + k * f0 + drag + grade;
        let drivers = self.transfer_drivers(pull, f0, drag, grade, m0, spin0);
        let n = self.axles.min(MAX_AXLES);
        let mut axle_n = [0.0; MAX_AXLES];
        for (c, load) in self.transfer[..n].iter().zip(&mut axle_n) {
            *load = self.axle_load_n(c, &drivers, lf);
            if demand.abs() >= margin * (mu.mu * *load) {
                return None;
            }
        }
        Some(Rolling { cylinder_kpa, shoe_n, mu, demand_n: demand, axle_n, frr_n: frr, drag_n: drag, grade_n: grade })
    }

    /// A composition-shoed wagon without a dynamic brake observed at the train's acceleration
    /// `accel_mps2` ([`Lumped::rolling_at`] at its own cylinder pressure), its rows written as
    /// [`Lumped::force`] and [`Lumped::observe_axles`] (creepage [`Creepage::SlidingOnly`])
    /// would write them, to the bit, and its cylinder's exponential once. None, with nothing
    /// written, where an axle is at its limit or locked or the shoes are not composition:
    /// those take the general path.
    #[allow(clippy::too_many_arguments)]
    #[inline(always)]
    pub fn observe_rolling(
        &self,
        env: &Environment,
        alike: &Alike,
        grade_cache: &mut GradeCache,
        x: f64,
        v: f64,
        accel_mps2: f64,
        o: &mut Observation,
    ) -> Option<RollingShare> {
        let i = self.index;
        let kpa = env.cylinder_kpa(i, alike.t_s);
        let r = self.rolling_at(env, alike, grade_cache, kpa, x, v, accel_mps2, 1.0)?;
        let n = self.axles.min(MAX_AXLES);
        let (k, rolling) = (self.axles as f64, n as f64);
        let demand = r.demand_n;
        // The general path adds its sliding axles' force, here none: a signed zero, so that
        // the sum's bits (a zero's sign included) are that path's.
        let f_slide = demand.signum() * 0.0;
        let rail_n = rolling * demand + f_slide + k * r.frr_n + r.drag_n;
        let shared = Shared {
            speed_mps: v,
            mu: r.mu.mu,
            dynamic_nm: DynamicBrake::default().force_n * self.r0_m,
            air_nm: alike.air_nm + r.shoe_n * self.r0_m,
            shoe_n: r.shoe_n,
        };
        self.write_rows(o, n, shared, |q| {
            let fnorm = demand.abs() / (r.mu.mu * r.axle_n[q]);
            (fnorm, if fnorm >= 1.0 { 1.0 } else { 0.0 }, r.axle_n[q])
        });
        if let Some(c) = o.cylinder_kpa.get_mut(i) {
            *c = r.cylinder_kpa;
        }
        Some(RollingShare { rail_n, grade_n: r.grade_n, mass_kg: self.mass_kg + self.spin_mass_kg * rolling })
    }
}

/// What an observation reports as a rolling axle's creepage.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Creepage {
    /// The creepage Kalker's law gives its normalized creep force at its load.
    Kalker,
    /// None: 1 where it slides, 0 where it rolls. For the rigid model's wagons, which roll
    /// wherever it sums them (one that slides is evaluated on its own): their creepage is a
    /// statistic only, and inverting Kalker's law per axle per step was half of a 100-car run.
    SlidingOnly,
    /// Kalker's where it could exceed this lock-up creepage (the lock-up verdict's threshold,
    /// `ModelOptions::lockup_creepage`), 0 elsewhere: for a run that reads it for that verdict
    /// alone (a distance-only run). ξ = τμN/k(N) with τ ≤ 1 and k = K·N^(2/3) is at most
    /// μN^(1/3)/K, so it can exceed ξ_lock only where μ³N > (ξ_lock·K)³.
    BeyondLockup(f64),
}

impl Creepage {
    /// Whether a rolling axle under `wheel_load_n` on `mu` needs its creepage read.
    #[inline(always)]
    fn read(self, wheel_load_n: f64, mu: f64, ellipse: &Ellipse) -> bool {
        match self {
            Creepage::Kalker => true,
            Creepage::SlidingOnly => false,
            // Half the bound's cube, a margin far beyond the rounding of either side.
            Creepage::BeyondLockup(lock) => {
                mu * mu * mu * wheel_load_n > 0.5 * (lock * ellipse.creep_stiffness_per_load23).powi(3)
            }
        }
    }
}

/// A lumped vehicle's own forces at one (t, y) ([`Lumped::force`]), positive retarding.
#[derive(Clone, Copy, Debug)]
pub struct VehicleForce {
    /// Every axle's creep force, rolling resistance and drag (N).
    pub rail_n: f64,
    /// (column of y, ∂rail_n/∂y): v, x, the dynamic brake's extra column, the pull's six.
    pub rail_partials: [(usize, f64); 9],
    /// Grade and curves (N); zero on level track.
    pub grade_n: f64,
    /// d(grade_n)/dx (N/m).
    pub d_grade: f64,
    /// Of `rail_n`, the brakes of the rolling axles (N).
    pub brakes_n: f64,
    /// Of `rail_n`, the sliding axles' creep force (N).
    pub creep_n: f64,
    /// Of `rail_n`, rolling resistance and drag (N).
    pub resistance_n: f64,
}

/// Creepage that gives a normalized creep force `fnorm` on a wheel of creep stiffness k
/// ([`Ellipse::creep_stiffness_n`]) under `wheel_load`: Kalker's f inverted, then τ = kξ/(μN)
/// solved for ξ. The stiffness's cube root only where there is creep: a wagon whose brake has
/// not applied yet has none (the wagons behind the onset landed on, at each landing of the
/// propagation: a third of a 100-car hybrid stop's cube roots).
fn creepage_for(fnorm: f64, wheel_load: f64, ellipse: &Ellipse, mu: f64) -> f64 {
    if fnorm <= 0.0 {
        return 0.0;
    }
    let tau = tau_for(fnorm);
    tau * mu * wheel_load / ellipse.creep_stiffness_n(wheel_load)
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
