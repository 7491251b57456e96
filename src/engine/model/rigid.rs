//! Rigid fidelity: the train as one body on the profile, for runs whose distance is all that is
//! asked (the samples of a confidence level, the points of a braking curve).
//!
//! Every vehicle keeps its own forces, as a [`Lumped`] vehicle has them: its air brake with its
//! own onset and cylinder, its shoes' friction, its resistance, the grade and curves under its
//! centre, the locomotives' dynamic brake ([`super::tracking`]). Only the couplers are gone:
//! every vehicle moves with the train, so the net pull of its couplers is what gives it the
//! train's acceleration (quasi-static couplers), and each coupler's force follows from the
//! vehicles ahead of it. The axles' dynamic loads follow from that pull as in the lumped vehicle,
//! so a car's slide risk is its demand against μN at its dynamic load, as at the other
//! fidelities.
//!
//! y = [s, y_m of each locomotive | v, ẏ_m of each locomotive], s the train's displacement.
//!
//! What makes it fast: the wagons whose shoes' friction is a function of speed alone
//! (composition shoes, the default) cannot differ from each other but in their onset, so their
//! shoe forces are one sum, μ_s(v) · Σ k_i F_i(t), the cylinders' exponentials summed once per
//! evaluation by prefix sums over the onsets ([`Group`]). Their rolling resistance and drag sum
//! the same way. They are evaluated one by one only at the accepted steps (the observation,
//! which also finds their couplers and slide risk). A wagon of the group found at its adhesion
//! limit there is no longer one of the group: the run is repeated with it evaluated on its own
//! ([`crate::engine::predict`]), where its axles slide as the lumped vehicle's do.

use super::environment::Environment;
use super::forces::Sink;
use super::lumped::{Alike, Cols, Creepage, DynamicBrake, Lumped, Meeting, VehicleForce, Wheel};
use super::tracking::{Braked, RefCols, TrackingBrakes};
use super::{Observation, TrainModel};
use crate::engine::adhesion::Adhesion;
use crate::engine::brakes::pneumatic::Shoe;
use crate::engine::control::{MracParams, PidParams};
use crate::engine::scenario::{Control, Scenario, GRAVITY_MPS2};
use crate::engine::solver::{Jacobian, System};
use crate::engine::track::GradeCache;
use crate::engine::units::{mps_to_kmh, KMH_PER_MPS};
use crate::engine::vehicle::VehicleKind;
use std::cell::RefCell;

/// The vehicles whose forces are summed as one ([`RigidModel`]): wagons with composition shoes.
#[derive(Clone, Debug, Default)]
struct Group {
    /// Their indices in the consist.
    members: Vec<usize>,
    /// Their mass with every wheelset's spin inertia (kg).
    m_eff_kg: f64,
    /// Their axles.
    axles: f64,
    /// The smallest and largest of their centres' initial track positions (m).
    x0_span_m: (f64, f64),
    /// Their mass (t), for the Davis formula (affine in the mass per axle).
    tonnes: f64,
    /// Their aerodynamic coefficients summed (N·s²/m²).
    drag: f64,
    /// Σ axles/r0 over them (1/m): the seed's air-brake torque per axle as a force at the rail.
    axles_per_radius_per_m: f64,
    /// Onsets of their air brakes, increasing (s).
    onsets_s: Vec<f64>,
    /// Prefix sums of w_i, each wagon's shoe normal force of all its axles at the target
    /// pressure times its friction factor (N), in onset order.
    sum_w_n: Vec<f64>,
    /// Prefix sums of w_i · exp((t_i − t_ref)/τ) (N).
    sum_we_n: Vec<f64>,
    /// t_ref: the first onset (s), so the exponentials stay near 1.
    t_ref_s: f64,
    /// Cylinder time constant τ (s); zero for a step to the target.
    tau_s: f64,
    /// exp((t_i − t_ref)/τ) of every vehicle's onset t_i, by consist index (one for those
    /// outside the group): a distance-only run's observation reads the group's cylinders from
    /// it ([`Group::cylinder_kpa`]).
    onset_factor: Vec<f64>,
    /// Every wagon of the group at once ([`Bound`]).
    bound: Bound,
}

/// How close to its adhesion limit a wagon may come in a distance-only observation's readings
/// (its cylinder at one exponential per observation, [`Group::cylinder_kpa`], or the group's
/// [`Bound`]) and still be taken as rolling without the exact reading: both differ from the
/// exact arithmetic by rounding, some 1e-15 of the forces compared, a million times less.
const SCREEN_MARGIN: f64 = 1.0 - 1e-9;

/// The least and the most of one term over the group's wagons and axles.
#[derive(Clone, Copy, Debug)]
struct Span(f64, f64);

impl Default for Span {
    fn default() -> Self {
        Span(f64::INFINITY, f64::NEG_INFINITY)
    }
}

impl Span {
    fn take(&mut self, x: f64) {
        *self = Span(self.0.min(x), self.1.max(x));
    }
    /// The least of the term times x over the group.
    fn least_times(&self, x: f64) -> f64 {
        (self.0 * x).min(self.1 * x)
    }
}

/// One bound on every wagon of the group at once, for a distance-only observation: where the
/// most any wagon's brakes can ask stays clear of the least μN any of its axles can give, no
/// wagon reaches its adhesion limit and none need be read ([`RigidModel::group_clear`]).
///
/// A rolling wagon j's axle q slides where d_j ≥ u·L_jq, u = μ × the load factor, d_j its
/// brakes' demand, L_jq its dynamic load over the load factor: with [`LoadTerms`], n0 + A·a +
/// P·G_j + Q·D_j + F·(d_j + r_j), G_j = m_j·γ its grade force (γ the grade's force per kg, one
/// value over a uniform span), D_j = c_j·v|v| its drag, r_j = α + β·w_j its rolling resistance
/// per axle (the Davis formula is affine in the tonnes per axle w_j). So none slides where
/// d_max·max(0, 1 − u·F_min) < u·(least of every other term), and none's static estimate
/// slides (what [`LoadTerms`] assume) where d_max < u·n0_min. d_max: the highest shoe force per
/// kPa times friction factor at the first onset's cylinder pressure, every cylinder's upper
/// bound, plus the seed's torque over the smallest wheel radius.
#[derive(Clone, Copy, Debug, Default)]
struct Bound {
    n0_n: Span,
    per_accel_kg: Span,
    /// P·m_j: per newton per kilogram of grade force.
    per_grade_kg: Span,
    /// Q·c_j: per v|v|.
    per_drag: Span,
    per_rail: Span,
    /// F·w_j: per newton per tonne of Davis's resistance per axle.
    per_rail_t: Span,
    /// Largest 1/r0 (1/m).
    inv_r0_per_m: f64,
    /// Largest shoe normal force per kPa times the shoe's friction factor (N/kPa).
    shoe_per_kpa_n: f64,
}

impl Bound {
    fn of(members: &[usize], lumped: &[Lumped], env: &Environment) -> Self {
        let mut b = Bound::default();
        for &i in members {
            let l = &lumped[i];
            for t in l.load_terms() {
                b.n0_n.take(t.n0_n);
                b.per_accel_kg.take(t.per_accel_kg);
                b.per_grade_kg.take(t.per_grade * l.mass_kg);
                b.per_drag.take(t.per_drag * l.drag);
                b.per_rail.take(t.per_rail);
                b.per_rail_t.take(t.per_rail * l.w_ws_t);
            }
            b.inv_r0_per_m = b.inv_r0_per_m.max(1.0 / l.r0_m);
            if let Some(a) = env.air.get(i) {
                b.shoe_per_kpa_n = b.shoe_per_kpa_n.max(a.force_per_kpa_n * a.friction_factor);
            }
        }
        b
    }
}

impl Group {
    /// Wagon i's cylinder pressure at time t (kPa) for a distance-only observation, `e_t` being
    /// exp(−(t − t_ref)/τ): p_t (1 − e_t · exp((t_i − t_ref)/τ)), the law of
    /// [`crate::engine::brakes::pneumatic::Pneumatic::cylinder_kpa`] with one exponential per
    /// observation instead of one per wagon (the exact one where the product is not finite).
    fn cylinder_kpa(&self, env: &Environment, i: usize, t: f64, e_t: f64) -> f64 {
        let (Some(p), Some(a)) = (&env.pneumatic, env.air.get(i)) else { return 0.0 };
        if t <= a.onset_s {
            return 0.0;
        }
        let pt = p.target_kpa();
        if self.tau_s <= 0.0 {
            return pt;
        }
        let f = e_t * self.onset_factor[i];
        if f.is_finite() {
            (pt * (1.0 - f)).max(0.0)
        } else {
            p.cylinder_kpa(t, a.onset_s).0
        }
    }

    /// exp(−(t − t_ref)/τ) ([`Group::cylinder_kpa`]).
    fn decay(&self, t: f64) -> f64 {
        if self.tau_s > 0.0 {
            (-(t - self.t_ref_s) / self.tau_s).exp()
        } else {
            0.0
        }
    }

    /// The group's shoe normal force times each shoe's friction factor at time t (N): Σ w_i (1 −
    /// exp(−(t − t_i)/τ)) over the onsets before t (the cylinder law of
    /// [`crate::engine::brakes::pneumatic::Pneumatic::cylinder_kpa`]).
    fn shoe_normal_n(&self, t: f64) -> f64 {
        let j = self.onsets_s.partition_point(|&o| o < t);
        if j == 0 {
            return 0.0;
        }
        if self.tau_s <= 0.0 {
            return self.sum_w_n[j - 1];
        }
        (self.sum_w_n[j - 1] - (-(t - self.t_ref_s) / self.tau_s).exp() * self.sum_we_n[j - 1]).max(0.0)
    }
}

/// The rigid model of a scenario.
pub struct RigidModel {
    scenario: Scenario,
    env: Environment,
    lumped: Vec<Lumped>,
    tracking: TrackingBrakes,
    n_ctrl: usize,
    /// Vehicles evaluated one by one: the locomotives, wagons whose shoe friction depends on the
    /// block force (cast iron), and those asked for ([`RigidModel::new`]).
    single: Vec<usize>,
    group: Group,
    rate: Vec<usize>,
    momentum: Vec<(usize, f64)>,
    /// Wagons of the group that an observation found at their adhesion limit.
    slid: RefCell<Vec<usize>>,
    /// The front vehicle and those in `single`, in consist order: what a distance-only
    /// observation reads one by one where the group is cleared at once.
    front_and_single: Vec<usize>,
    /// The environment's breakpoints but the group's onsets: each is a kink in one wagon's
    /// share of a sum over a hundred, which the error control steps over (landing on every
    /// one took most of a 100-car run's steps).
    breakpoints: Vec<f64>,
    /// The single vehicles' wheels and forces within one evaluation: kept between
    /// evaluations rather than allocated in each.
    scratch: RefCell<Scratch>,
}

/// [`RigidModel::scratch`].
#[derive(Default)]
struct Scratch {
    singles: Vec<(usize, Wheel, DynamicBrake)>,
    forces: Vec<VehicleForce>,
}

impl RigidModel {
    /// The model, with the vehicles `single` (and every locomotive, and every wagon whose shoe
    /// friction depends on its block force) evaluated one by one.
    pub fn new(s: &Scenario, single: &[usize]) -> Self {
        let env = Environment::new(s);
        let tracking = TrackingBrakes::new(s, &env.ellipse);
        let n_ctrl = tracking.n_ctrl();
        let np = 1 + n_ctrl;
        let lumped: Vec<Lumped> = s
            .vehicles
            .iter()
            .zip(s.vehicle_centres_m())
            .enumerate()
            .map(|(i, (v, x0))| Lumped::of(s, i, v, x0))
            .collect();
        let alone = |i: usize| {
            let v = &s.vehicles[i];
            v.kind == VehicleKind::Locomotive || v.brake.shoe != Shoe::Composition || single.contains(&i)
        };
        let (single, members): (Vec<usize>, Vec<usize>) = (0..s.vehicles.len()).partition(|&i| alone(i));
        let mut group = Group { members, x0_span_m: (f64::INFINITY, f64::NEG_INFINITY), ..Group::default() };
        for &i in &group.members {
            let (v, l) = (&s.vehicles[i], &lumped[i]);
            group.x0_span_m = (group.x0_span_m.0.min(l.x0_m), group.x0_span_m.1.max(l.x0_m));
            group.m_eff_kg += l.m_eff_kg;
            group.axles += l.axles as f64;
            group.tonnes += l.mass_kg / 1000.0;
            group.drag += l.drag;
            group.axles_per_radius_per_m += l.axles as f64 / v.wheel_radius_m;
        }
        if let Some(p) = &env.pneumatic {
            let mut brakes: Vec<(f64, f64)> = group
                .members
                .iter()
                .map(|&i| {
                    let a = &env.air[i];
                    let w = a.force_per_kpa_n * p.target_kpa() * lumped[i].axles as f64 * a.friction_factor;
                    (a.onset_s, w)
                })
                .filter(|b| b.0.is_finite() && b.1 > 0.0)
                .collect();
            brakes.sort_by(|a, b| a.0.total_cmp(&b.0));
            group.tau_s = p.cylinder_time_constant_s;
            group.t_ref_s = brakes.first().map_or(0.0, |b| b.0);
            let (mut w_sum, mut we_sum) = (0.0, 0.0);
            for (t, w) in brakes {
                w_sum += w;
                if group.tau_s > 0.0 {
                    we_sum += w * ((t - group.t_ref_s) / group.tau_s).exp();
                }
                group.onsets_s.push(t);
                group.sum_w_n.push(w_sum);
                group.sum_we_n.push(we_sum);
            }
            group.onset_factor = vec![1.0; s.vehicles.len()];
            if group.tau_s > 0.0 {
                for &i in &group.members {
                    group.onset_factor[i] = ((env.air[i].onset_s - group.t_ref_s) / group.tau_s).exp();
                }
            }
        }
        group.bound = Bound::of(&group.members, &lumped, &env);
        let front_and_single = std::iter::once(0).chain(single.iter().copied().filter(|&i| i != 0)).collect();
        let single_onsets = single.iter().filter_map(|&i| env.air.get(i)).map(|a| a.onset_s).filter(|t| t.is_finite());
        let breakpoints = Environment::breakpoints(s, single_onsets.collect());
        Self {
            breakpoints,
            momentum: vec![(np, 1.0)],
            rate: (0..np).collect(),
            lumped,
            tracking,
            n_ctrl,
            single,
            group,
            env,
            scenario: s.clone(),
            slid: RefCell::new(Vec::new()),
            front_and_single,
            scratch: RefCell::new(Scratch::default()),
        }
    }

    /// Wagons of the group that reached their adhesion limit at an observed step: a run that
    /// has any is to be repeated with them evaluated one by one.
    pub fn group_slid(&self) -> Vec<usize> {
        self.slid.borrow().clone()
    }

    /// The vehicles evaluated one by one.
    pub fn single(&self) -> &[usize] {
        &self.single
    }

    fn np(&self) -> usize {
        1 + self.n_ctrl
    }

    /// Where vehicle i's reference model sits, if it has one.
    fn ref_cols(&self, i: usize) -> Option<RefCols> {
        let np = self.np();
        self.tracking.controller_of(i).map(|k| RefCols { ym: 1 + k, ymd: np + 1 + k, row: 1 + k })
    }

    fn cols(&self) -> Cols {
        Cols { x: 0, v: self.np(), row: 0 }
    }

    /// The grade cache for the group's wagons at displacement s.
    fn grade_cache(&self, s: f64) -> GradeCache {
        let (rear, front) = self.group.x0_span_m;
        GradeCache::over(&self.env.track, rear + s, front + s)
    }

    /// Whether [`Bound`] shows that no wagon of the group reaches its adhesion limit at this
    /// observation (at `alike`'s time, the train's displacement s, speed v, its acceleration a,
    /// `e_t` as in [`Group::cylinder_kpa`]), the bound's two sides [`SCREEN_MARGIN`] apart. False where it
    /// cannot say: μ depending on position, the gradient not one value under the group, or
    /// the train not moving forward.
    fn group_clear(&self, alike: &Alike, grade: &GradeCache, s: f64, v: f64, a: f64, e_t: f64) -> bool {
        let (g, b, t) = (&self.group, &self.group.bound, alike.t_s);
        let Some(mu) = alike.mu else { return false };
        if alike.air_nm < 0.0 {
            return false;
        }
        // The grade's force on one kilogram, the same under every wagon of a uniform span.
        let gamma = if self.env.level {
            0.0
        } else if grade.is_uniform() {
            self.env.track.force_at(self.group.x0_span_m.0 + s, 1.0, GRAVITY_MPS2).0
        } else {
            return false;
        };
        if g.members.is_empty() || v <= 0.0 {
            return g.members.is_empty();
        }
        let first_kpa = match &self.env.pneumatic {
            Some(p) if t > g.t_ref_s => p.target_kpa() * if g.tau_s > 0.0 { 1.0 - e_t } else { 1.0 },
            _ => 0.0,
        };
        let th = alike.coulomb_tanh;
        let d_max = alike.air_nm * b.inv_r0_per_m + b.shoe_per_kpa_n * alike.shoe_mu * th * first_kpa;
        let u = mu.mu * alike.load_factor;
        let rolling = self.env.rolling.force_at_tanh(0.0, v, self.env.eps_coulomb_mps, th).0;
        let per_tonne = self.env.rolling.force_at_tanh(1.0, v, self.env.eps_coulomb_mps, th).0 - rolling;
        let least = b.n0_n.0
            + b.per_accel_kg.least_times(a)
            + b.per_grade_kg.least_times(gamma)
            + b.per_drag.least_times(v * v)
            + b.per_rail.least_times(rolling)
            + b.per_rail_t.least_times(per_tonne);
        let most = d_max * (1.0 - u * b.per_rail.0).max(0.0);
        least > 0.0 && most < SCREEN_MARGIN * u * least && d_max < SCREEN_MARGIN * u * b.n0_n.0
    }

    /// The group's retarding force at (t, s, v) (N) with its partials in v and s.
    fn group_force(&self, t: f64, s: f64, v: f64, th: f64) -> (f64, f64, f64) {
        let g = &self.group;
        if g.members.is_empty() {
            return (0.0, 0.0, 0.0);
        }
        let eps = self.env.eps_coulomb_mps;
        let (mut f, mut dv, mut ds) = (0.0, 0.0, 0.0);
        let fn_n = g.shoe_normal_n(t);
        if fn_n > 0.0 {
            // Composition friction is the same law for every shoe of the group (the per-shoe
            // friction factor is in the sum); smoothed through standstill as each shoe is.
            let (mu, dmu) = Shoe::Composition.friction(mps_to_kmh(v.abs()), 0.0);
            let (ret, dret) = (mu * fn_n, dmu * KMH_PER_MPS * fn_n);
            f += ret * th;
            dv += dret * v.signum() * th + ret * (1.0 - th * th) / eps;
        }
        let (air, dair) = Lumped::air(&self.scenario, &self.env, v, th);
        f += g.axles_per_radius_per_m * air;
        dv += g.axles_per_radius_per_m * dair;
        // Davis is affine in the mass per axle: the group's axles at their mean.
        let (frr, dfrr) = self.env.rolling.force_at_tanh(g.tonnes / g.axles, v, eps, th);
        f += g.axles * frr + g.drag * v * v.abs();
        dv += g.axles * dfrr + 2.0 * g.drag * v.abs();
        if !self.env.level {
            let mut cache = self.grade_cache(s);
            for &i in &g.members {
                let l = &self.lumped[i];
                let (fg, dfg) = self.env.track.force_at_cached(l.x0_m + s, l.mass_kg, GRAVITY_MPS2, &mut cache);
                f += fg;
                ds += dfg;
            }
        }
        (f, dv, ds)
    }

    fn evaluate(&self, t: f64, y: &[f64], sink: &mut Sink) {
        let at = self.cols();
        let (s, v) = (y[at.x], y[at.v]);
        let th = (v / self.env.eps_coulomb_mps).tanh();
        let (fg, dfg_v, dfg_s) = self.group_force(t, s, v, th);
        // First the train's acceleration with every single vehicle at its static axle loads,
        // then each one's dynamic loads under the pull that gives it that acceleration.
        let mut scratch = self.scratch.borrow_mut();
        let Scratch { singles, forces } = &mut *scratch;
        singles.clear();
        forces.clear();
        let (mut f0, mut m0) = (fg, self.group.m_eff_kg);
        for &i in &self.single {
            let (p, l) = (&self.scenario.vehicles[i], &self.lumped[i]);
            let w = l.wheel(&self.scenario, &self.env, t, s, v);
            let braked = Braked { i, p, n0_n: l.n0_n, v_col: at.v, rc: self.ref_cols(i), w: &w };
            let dynb = self.tracking.brake(&self.scenario, braked, t, y, sink);
            let (f, m) = l.static_force(&self.env, v, &w, &dynb);
            f0 += f;
            m0 += m;
            singles.push((i, w, dynb));
        }
        let a0 = -f0 / m0;
        let mut mass = self.group.m_eff_kg;
        for (i, w, dynb) in singles.iter() {
            let l = &self.lumped[*i];
            let pull = l.quasi_static_pull(&self.env, v, w, dynb, a0, at);
            let ld = l.loads(&self.env, v, w, dynb, &pull);
            mass += ld.mass_kg;
            forces.push(l.force(&self.env, at, w, dynb, &pull, &ld));
        }
        let c = -1.0 / mass;
        sink.apply(&[(at.row, c)], fg, &[(at.v, dfg_v), (at.x, dfg_s)]);
        for f in forces.iter() {
            sink.apply(&[(at.row, c)], f.rail_n, &f.rail_partials);
            if !self.env.level {
                sink.apply(&[(at.row, c)], f.grade_n, &[(at.x, f.d_grade)]);
            }
        }
    }

    fn prepare_observation(&self, o: &mut Observation) {
        let n = self.scenario.vehicles.len();
        if o.normalized_creep.len() != n {
            *o = Observation::for_consist(&self.axle_counts());
        }
        o.controllers.clear();
        o.shoe_force_n = 0.0;
        if self.env.pneumatic.is_some() && o.cylinder_kpa.len() != n {
            o.cylinder_kpa = vec![0.0; n];
        }
    }
}

impl System for RigidModel {
    fn n_pos(&self) -> usize {
        self.np()
    }
    fn n(&self) -> usize {
        2 * self.np()
    }
    fn rate_index(&self) -> &[usize] {
        &self.rate
    }
    fn eval(&self, t: f64, y: &[f64], dudt: &mut [f64], jac: Option<&mut Jacobian>) {
        dudt.iter_mut().for_each(|v| *v = 0.0);
        self.evaluate(t, y, &mut Sink { dudt, jac });
    }
    fn elimination_order(&self) -> Vec<usize> {
        // Reference models first (each couples to the train's speed only), then the train.
        (1..self.np()).chain(std::iter::once(0)).collect()
    }
    fn atol(&self) -> Vec<f64> {
        let s = self.scenario.model.rtol / 1e-6;
        let np = self.np();
        (0..2 * np)
            .map(|i| match i {
                0 => 1e-4,
                _ if i < np => 1e-5,
                _ if i == np => 1e-5,
                _ => 1e-4,
            } * s)
            .collect()
    }
    fn time_breakpoints(&self) -> Vec<f64> {
        self.breakpoints.clone()
    }
    fn depends_on_time(&self, t0: f64, t1: f64) -> bool {
        let app = self.scenario.braking.application;
        t1 > app.delay_s && t0 < app.delay_s + app.ramp_s
            || matches!(self.env.adhesion.model(), Adhesion::ByTime(_))
            || matches!(self.scenario.braking.control, Control::TorqueRamp { .. })
            || self.env.air_depends_on_time(t0, t1)
    }
}

impl TrainModel for RigidModel {
    fn accept_step(&self, o: &Observation) -> bool {
        // Only the vehicles evaluated on their own brake at their axles' loads; a wagon of the
        // group that reaches its limit makes the run start again with it on its own.
        self.single.iter().fold(false, |changed, &i| self.lumped[i].accept(o) | changed)
    }
    fn initial_state(&self) -> Vec<f64> {
        self.lumped.iter().for_each(Lumped::reset);
        let mut y = vec![0.0; 2 * self.np()];
        y[self.np()] = self.scenario.initial_speed_mps;
        y
    }

    /// Every vehicle one by one at the train's acceleration `dydt` has: its axles' loads under
    /// the pull that gives it that acceleration, its couplers' forces from the vehicles ahead
    /// (C_i = C_{i−1} − (m_i·a + R_i), R_i its own retarding force), and whether a wagon of the
    /// group reached its adhesion limit.
    fn observe_into(&self, t: f64, y: &[f64], dydt: &[f64], o: &mut Observation) {
        self.prepare_observation(o);
        let at = self.cols();
        let (s, v) = (y[at.x], y[at.v]);
        let a = dydt[at.v];
        let mut scratch = vec![0.0; self.np()];
        let mut sink = Sink { dudt: &mut scratch, jac: None };
        let mut coupler = 0.0;
        let mut kinetic = 0.0;
        let alike = Alike::at(&self.scenario, &self.env, t, v);
        let mut grade = if self.env.level { GradeCache::default() } else { self.grade_cache(s) };
        let distance_only = self.scenario.output.distance_only;
        let e_t = self.group.decay(t);
        // Only whether they reach their adhesion limit is asked of the group's wagons in a
        // distance-only run (no rows, no couplers): all of them at once where the bound shows
        // none does, else each one at the one-exponential reading of its cylinder, read
        // exactly where that is not clear of its limit.
        let clear = distance_only && self.group_clear(&alike, &grade, s, v, a, e_t);
        if clear {
            for &i in self.group.members.iter().filter(|&&i| i != 0) {
                o.rolling_uniformly[i] = true;
                kinetic += 0.5 * self.lumped[i].m_eff_kg * v * v;
            }
        }
        // Cleared, the group's wagons are done: only the vehicles on their own and the front.
        let every = (!clear).then_some(0..self.scenario.vehicles.len());
        let few = clear.then_some(self.front_and_single.iter().copied());
        for i in every.into_iter().flatten().chain(few.into_iter().flatten()) {
            let (p, l) = (&self.scenario.vehicles[i], &self.lumped[i]);
            let alone = self.single.binary_search(&i).is_ok();
            if distance_only && !alone && i != 0 {
                let kpa = self.group.cylinder_kpa(&self.env, i, t, e_t);
                if l.rolling_at(&self.env, &alike, &mut grade, kpa, s, v, a, SCREEN_MARGIN).is_some() {
                    o.rolling_uniformly[i] = true;
                    kinetic += 0.5 * l.m_eff_kg * v * v;
                    continue;
                }
            }
            // The front vehicle reports the motor's signals (TrackingBrakes::observe): it takes
            // the general path even as a wagon.
            let rolling =
                if alone || i == 0 { None } else { l.observe_rolling(&self.env, &alike, &mut grade, s, v, a, o) };
            o.rolling_uniformly[i] = rolling.is_some();
            if let Some(r) = rolling {
                coupler -= r.mass_kg * a + r.rail_n + r.grade_n;
                if let Some(c) = o.coupler_force_n.get_mut(i).filter(|_| !distance_only) {
                    *c = coupler;
                }
                kinetic += 0.5 * r.mass_kg * v * v;
                continue;
            }
            let w = l.wheel(&self.scenario, &self.env, t, s, v);
            let braked = Braked { i, p, n0_n: l.n0_n, v_col: at.v, rc: self.ref_cols(i), w: &w };
            let dynb: DynamicBrake = self.tracking.brake(&self.scenario, braked, t, y, &mut sink);
            let pull = l.quasi_static_pull(&self.env, v, &w, &dynb, a, at);
            let ld = l.loads(&self.env, v, &w, &dynb, &pull);
            let f = l.force(&self.env, at, &w, &dynb, &pull, &ld);
            let creepage = match (alone, distance_only) {
                (true, false) => Creepage::Kalker,
                (true, true) => Creepage::BeyondLockup(self.scenario.model.lockup_creepage),
                (false, _) => Creepage::SlidingOnly,
            };
            let meets = Meeting { wheel: &w, dynb: &dynb, pull: &pull, loads: &ld };
            l.observe_axles(&self.env, t, v, meets, creepage, o);
            if !distance_only {
                self.tracking.observe(&self.scenario, braked, t, y, &dynb, o);
            }
            if !alone && ld.slides.iter().take(l.axles).any(|&b| b) {
                let mut slid = self.slid.borrow_mut();
                if !slid.contains(&i) {
                    slid.push(i);
                }
            }
            coupler -= ld.mass_kg * a + f.rail_n + f.grade_n;
            if let Some(c) = o.coupler_force_n.get_mut(i).filter(|_| !distance_only) {
                *c = coupler;
            }
            kinetic += 0.5 * ld.mass_kg * v * v;
        }
        o.front_position_m = s;
        o.mean_speed_mps = v;
        o.mean_accel_mps2 = a;
        o.kinetic_energy_j = kinetic;
        o.elastic_energy_j = 0.0;
        o.work_j = None;
    }
    fn momentum_weights(&self) -> &[(usize, f64)] {
        &self.momentum
    }
    fn front_position_index(&self) -> usize {
        0
    }
    fn holding_n(&self, t: f64, y: &[f64]) -> (f64, f64) {
        let centres: Vec<f64> = self.lumped.iter().map(|l| l.x0_m + y[0]).collect();
        self.env.holding_n(&self.scenario.vehicles, t, &centres)
    }
    fn axle_counts(&self) -> Vec<usize> {
        self.scenario.vehicles.iter().map(|c| c.axles()).collect()
    }
    fn measurement(&self) -> Option<crate::engine::control::MeasurementKind> {
        // As the reduced model: no estimator states, the curve read at the static axle loads.
        match &self.scenario.braking.control {
            Control::Mrac(MracParams { measurement, .. }) | Control::Pid(PidParams { measurement, .. }) => {
                Some(measurement.without_estimator())
            }
            Control::Notch { .. } | Control::TorqueRamp { .. } => None,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::engine::ptc::uncertainty::{perturb, Uncertainty};

    fn scenario(r: serde_json::Value) -> Scenario {
        let req: crate::api::PredictRequest = serde_json::from_value(r).expect("request");
        let mut s = req.into_scenario().expect("valid");
        s.model.fidelity = crate::engine::scenario::Fidelity::Rigid;
        s.for_distance()
    }

    fn train(wagon: &str, count: usize, mu: f64, application: &str, grade_permille: f64) -> Scenario {
        scenario(serde_json::json!({
            "consist": [{"preset": "locomotive_es44ac", "count": 2}, {"preset": wagon, "count": count}],
            "initial_speed_kmh": 80.0,
            "adhesion": {"constant": mu},
            "braking": {"dynamic_brake": false, "pneumatic": {"application": application}},
            "track": {"gradient_permille": [[-10000.0, grade_permille], [20000.0, grade_permille]]},
        }))
    }

    /// Over a grid of observed states (time, speed, the train's acceleration), how often
    /// [`RigidModel::group_clear`] clears the group, and how often some wagon is at its limit
    /// read exactly; panics where it clears a group with a wagon at its limit.
    fn check_bound(s: &Scenario) -> (usize, usize) {
        let m = RigidModel::new(s, &[]);
        let (mut cleared, mut at_limit) = (0, 0);
        for t in [0.5, 2.0, 5.0, 8.0, 15.0, 40.0, 90.0] {
            for v in [0.05, 1.0, 5.0, 15.0, 25.0] {
                for a in [-2.0, -1.0, -0.4, -0.1, 0.0, 0.3] {
                    let alike = Alike::at(s, &m.env, t, v);
                    let mut grade = if m.env.level { GradeCache::default() } else { m.grade_cache(0.0) };
                    let clear = m.group_clear(&alike, &grade, 0.0, v, a, m.group.decay(t));
                    let rolls = m.group.members.iter().filter(|&&i| i != 0).all(|&i| {
                        let kpa = m.env.cylinder_kpa(i, t);
                        m.lumped[i].rolling_at(&m.env, &alike, &mut grade, kpa, 0.0, v, a, 1.0).is_some()
                    });
                    assert!(!clear || rolls, "cleared a group with a wagon at its limit: t {t}, v {v}, a {a}");
                    cleared += usize::from(clear);
                    at_limit += usize::from(!rolls);
                }
            }
        }
        (cleared, at_limit)
    }

    #[test]
    fn the_group_bound_clears_only_groups_whose_every_wagon_rolls() {
        // Loaded hoppers on dry rail, level and on a descent: far from their limits, the bound
        // clears the group at most states (what makes a distance-only run cheap).
        for grade in [0.0, -10.0] {
            let (cleared, at_limit) = check_bound(&train("covered_hopper_loaded", 100, 0.3, "full_service", grade));
            assert_eq!(at_limit, 0);
            assert!(cleared > 150, "the bound cleared only {cleared} of 210 states on {grade} ‰");
        }
        // Empties in emergency on a wet rail: wagons at their limit at many states, which the
        // bound must never clear.
        let (_, at_limit) = check_bound(&train("covered_hopper_empty", 30, 0.06, "emergency", 0.0));
        assert!(at_limit > 20, "the check needs states with a wagon at its limit: {at_limit}");
        // Every car with its own brake force, shoe friction and mass (the sourced per-car
        // spreads of a sample), near the limit: empties on μ 0.12.
        let s = train("covered_hopper_empty", 50, 0.12, "full_service", -8.0);
        let u = Uncertainty { spreads: crate::engine::ptc::SOURCED, samples: 4, ..Uncertainty::default() };
        for f in u.draws(&s) {
            check_bound(&perturb(&s, &f));
        }
    }
}
