//! The right-hand side of chapter 3, body by body, in one pass that fills the rates, the
//! Jacobian rows (through [`Sink`]) and, when asked, the observation. The order of the forces
//! is the order of the Jacobian's entries, fixed by the first evaluation.

use super::super::forces::{Pass, Sink};
use super::super::lumped::{Cols, DynamicBrake, Loads, Lumped, Meeting, Pull, Wheel};
use super::super::{Observation, WorkTerms};
use super::{tb, xb, xw, zb, Car, CtrlOut, FullModel, TC, XC, ZC};
use crate::engine::brakes::MotorKind;
use crate::engine::coupler::CouplerForce;
use crate::engine::disturbance::Target;
use crate::engine::scenario::GRAVITY_MPS2;
use crate::engine::vehicle::VehicleParams;

/// One vehicle's place in the state: columns of y and rows of the u block.
pub(super) struct At<'a> {
    pub(super) c: &'a Car,
    np: usize,
    y: &'a [f64],
}

impl At<'_> {
    /// Column in y of local position j.
    pub(super) fn p(&self, j: usize) -> usize {
        self.c.p_off + j
    }
    /// Column in y of local rate j.
    pub(super) fn u(&self, j: usize) -> usize {
        self.np + self.c.u_off + j
    }
    /// Row in the u block of local rate j.
    pub(super) fn r(&self, j: usize) -> usize {
        self.c.u_off + j
    }
    fn pos(&self, j: usize) -> f64 {
        self.y[self.p(j)]
    }
    fn vel(&self, j: usize) -> f64 {
        self.y[self.u(j)]
    }
}

/// A vehicle's suspension constants for both sides (the factor 2 of eq 3.2, 3.6, 3.10), the
/// primary ones scaled by the chapter-6 disturbance.
struct Springs {
    kxs: f64,
    cxs: f64,
    kzs: f64,
    czs: f64,
    kxp: f64,
    cxp: f64,
    kzp: f64,
    czp: f64,
}

impl Springs {
    fn of(p: &VehicleParams, fp: f64) -> Self {
        Self {
            kxs: 2.0 * p.secondary_stiffness_x_n_per_m,
            cxs: 2.0 * p.secondary_damping_x_ns_per_m,
            kzs: 2.0 * p.secondary_stiffness_z_n_per_m,
            czs: 2.0 * p.secondary_damping_z_ns_per_m,
            kxp: 2.0 * fp * p.primary_stiffness_x_n_per_m,
            cxp: 2.0 * fp * p.primary_damping_x_ns_per_m,
            kzp: 2.0 * fp * p.primary_stiffness_z_n_per_m,
            czp: 2.0 * fp * p.primary_damping_z_ns_per_m,
        }
    }
}

impl FullModel {
    /// Core evaluation shared by rates, Jacobian and observation.
    pub(super) fn evaluate(&self, t: f64, y: &[f64], sink: &mut Sink, obs: Option<&mut Observation>) {
        let ctrl_out = self.controllers(t, y, sink);
        let mut pass = Pass { t, sink, power: WorkTerms::default(), obs };
        if let Some(o) = pass.obs() {
            o.controllers.clear();
            o.controllers.extend(ctrl_out.iter().map(|c| c.obs.clone()));
        }
        // A lumped vehicle's wheel and loads, found by the coupler from the vehicle ahead (which
        // needs its translating mass) and reused for its own forces: the same (t, y) either way.
        // Vehicle i's state is in slot i mod 2 and the coupler fills the other one in place: a
        // state moved in and out of an `Option` was two copies of 400 bytes per wagon per pass
        // (4 % of a 100-car hybrid stop's instructions).
        let mut slots = [LumpedState::default(), LumpedState::default()];
        let mut next_found = false;
        for (i, c) in self.cars.iter().enumerate() {
            let at = At { c, np: self.n_pos, y };
            let [even, odd] = &mut slots;
            let (st, next) = if i % 2 == 0 { (even, odd) } else { (odd, even) };
            if let Some(l) = &c.lumped {
                if !next_found {
                    self.lumped_state(i, l, t, y, None, st);
                }
                self.lumped_vehicle(&at, l, st, i, &mut pass);
                next_found = match st.behind {
                    Some(behind) => self.coupler_to_next(&at, i, Some((st.loads.mass_kg, behind)), next, &mut pass),
                    None => false,
                };
                continue;
            }
            let springs = Springs::of(&c.p, self.dist(Target::PrimarySuspension, t));
            let k = c.p.axles_per_bogie;
            for b in 0..2 {
                self.secondary_suspension(&at, &springs, b, &mut pass);
                for j in 0..k {
                    let q = b * k + j;
                    self.primary_suspension(&at, &springs, b, j, q, &mut pass);
                    self.wheelset(&at, i, q, &ctrl_out, &mut pass);
                }
            }
            self.aero_drag(&at, &mut pass);
            if !self.env.level {
                self.grade_and_curves(&at, &mut pass);
            }
            if i + 1 < self.cars.len() {
                next_found = self.coupler_to_next(&at, i, None, next, &mut pass);
            }
        }
        if let Some(a) = self.audit_off {
            let (dudt, power) = (&mut pass.sink.dudt, &pass.power);
            dudt[a] += power.brakes_j;
            dudt[a + 1] += power.resistance_j;
            dudt[a + 2] += power.creep_j;
            dudt[a + 3] += power.dampers_j;
        }
    }

    /// Columns of a lumped vehicle's (or a carbody's) x and v, and the row of its v.
    fn carbody_cols(&self, i: usize) -> Cols {
        let c = &self.cars[i];
        Cols { x: c.p_off + XC, v: self.n_pos + c.u_off + XC, row: c.u_off + XC }
    }

    /// Coupler from carbody i to carbody i + 1 (eq 3.7/3.8) with the chapter-6 factor.
    #[inline(always)]
    fn coupler(&self, i: usize, t: f64, y: &[f64]) -> CouplerForce {
        let (a, b) = (self.carbody_cols(i), self.carbody_cols(i + 1));
        let mut cp = self.env.coupler.force(y[a.x] - y[b.x], y[a.v] - y[b.v]);
        let fc = self.dist(Target::CouplerStiffnessAndDamping, t);
        if fc != 1.0 {
            // Stiffness and damping scale together, so the force and its partials do.
            cp.force_n *= fc;
            cp.d_disp *= fc;
            cp.d_rate *= fc;
            cp.damper_power_w *= fc;
            cp.elastic_energy_j *= fc;
        }
        cp
    }

    /// Lumped vehicle i's wheel, its couplers' pull and its axles' loads at (t, y) into `st`,
    /// `ahead` being the coupler ahead of it where the caller has it already (each coupler is
    /// found once per pass; three times, it was 6 % of a 100-car hybrid stop's instructions).
    fn lumped_state(&self, i: usize, l: &Lumped, t: f64, y: &[f64], ahead: Option<CouplerForce>, st: &mut LumpedState) {
        let own = self.carbody_cols(i);
        let (x, v) = (y[own.x], y[own.v]);
        st.wheel = l.wheel(&self.scenario, &self.env, t, x, v);
        let ahead = (i > 0).then(|| (ahead.unwrap_or_else(|| self.coupler(i - 1, t, y)), self.carbody_cols(i - 1)));
        st.behind = (i + 1 < self.cars.len()).then(|| self.coupler(i, t, y));
        st.pull = Pull::new(own, ahead, st.behind.map(|cp| (cp, self.carbody_cols(i + 1))));
        st.loads = l.loads(&self.env, v, &st.wheel, &DynamicBrake::default(), &st.pull);
    }

    /// A lumped vehicle under hybrid fidelity in state `st`: no dynamic brake (only
    /// locomotives have one, and they stay multibody), the friction brakes carried by
    /// quasi-static spin.
    fn lumped_vehicle(&self, at: &At, l: &Lumped, st: &LumpedState, i: usize, pass: &mut Pass) {
        let v = at.vel(XC);
        let cols = Cols { x: at.p(XC), v: at.u(XC), row: at.r(XC) };
        // The coupler from the front applied this vehicle's share at the same mass.
        let dynb = DynamicBrake::default();
        let meets = Meeting { wheel: &st.wheel, dynb: &dynb, pull: &st.pull, loads: &st.loads };
        l.apply(&self.env, cols, at.y, meets, pass);
        if let (Some(o), 0) = (pass.obs(), i) {
            // A wagon at the front: no motor, as the multibody wagon reports it.
            let b = &self.scenario.braking;
            match b.motor {
                MotorKind::Dc => o.motor_current_a = Some(0.0),
                MotorKind::Ac => o.excitation_frequency_hz = Some(b.ac.excitation_frequency_hz(0.0, v / l.r0_m)),
            }
        }
    }

    /// Secondary suspension between the carbody and bogie b, in x (eq 3.2/3.6) and z.
    fn secondary_suspension(&self, at: &At, sp: &Springs, b: usize, pass: &mut Pass) {
        let Pass { sink, power, .. } = pass;
        let p = &at.c.p;
        let (mc, ic) = (p.carbody_mass_kg, p.carbody_pitch_inertia_kgm2);
        let (mb, ib) = (p.bogie_mass_kg, p.bogie_pitch_inertia_kgm2);
        let (l1, h1, h2) = (p.bogie_half_spacing_m, p.secondary_height_m, p.bogie_secondary_height_m);
        let s = if b == 0 { 1.0 } else { -1.0 };
        // Secondary x, eq 3.2/3.6: F_b = 2k_xs(x_c − x_b) + 2c_xs(ẋ_c − ẋ_b).
        let e = at.pos(XC) - at.pos(xb(b));
        let ed = at.vel(XC) - at.vel(xb(b));
        let f = sp.kxs * e + sp.cxs * ed;
        sink.apply(
            &[(at.r(XC), -1.0 / mc), (at.r(TC), h1 / ic), (at.r(xb(b)), 1.0 / mb), (at.r(tb(b)), h2 / ib)],
            f,
            &[(at.p(XC), sp.kxs), (at.p(xb(b)), -sp.kxs), (at.u(XC), sp.cxs), (at.u(xb(b)), -sp.cxs)],
        );
        power.dampers_j += sp.cxs * ed * ed;
        // Secondary z: R_b = 2k_zs(z_c ± l1θ_c − z_b) + 2c_zs(…).
        let e = at.pos(ZC) + s * l1 * at.pos(TC) - at.pos(zb(b));
        let ed = at.vel(ZC) + s * l1 * at.vel(TC) - at.vel(zb(b));
        let f = sp.kzs * e + sp.czs * ed;
        sink.apply(
            &[(at.r(ZC), -1.0 / mc), (at.r(TC), -s * l1 / ic), (at.r(zb(b)), 1.0 / mb)],
            f,
            &[
                (at.p(ZC), sp.kzs),
                (at.p(TC), sp.kzs * s * l1),
                (at.p(zb(b)), -sp.kzs),
                (at.u(ZC), sp.czs),
                (at.u(TC), sp.czs * s * l1),
                (at.u(zb(b)), -sp.czs),
            ],
        );
        power.dampers_j += sp.czs * ed * ed;
    }

    /// Primary suspension between bogie b and its j-th wheelset q, in x (eq 3.10) and z.
    fn primary_suspension(&self, at: &At, sp: &Springs, b: usize, j: usize, q: usize, pass: &mut Pass) {
        let Pass { sink, power, .. } = pass;
        let p = &at.c.p;
        let (mb, ib, mw, h3) = (p.bogie_mass_kg, p.bogie_pitch_inertia_kgm2, p.wheelset_mass_kg, p.primary_height_m);
        let lam = p.axle_lever_m(j);
        // Primary x, eq 3.10: F_ws = 2k_xps(x_b − x_q) + 2c_xps(ẋ_b − ẋ_q); every wheelset's
        // force acts at h3 on the bogie pitch (physics.md §1).
        let e = at.pos(xb(b)) - at.pos(xw(q));
        let ed = at.vel(xb(b)) - at.vel(xw(q));
        let f = sp.kxp * e + sp.cxp * ed;
        sink.apply(
            &[(at.r(xb(b)), -1.0 / mb), (at.r(tb(b)), h3 / ib), (at.r(xw(q)), 1.0 / mw)],
            f,
            &[(at.p(xb(b)), sp.kxp), (at.p(xw(q)), -sp.kxp), (at.u(xb(b)), sp.cxp), (at.u(xw(q)), -sp.cxp)],
        );
        power.dampers_j += sp.cxp * ed * ed;
        // Primary z: R_q = 2k_zps(z_b + λθ_b) + 2c_zps(ż_b + λθ̇_b), z_ws = 0.
        let ez = at.pos(zb(b)) + lam * at.pos(tb(b));
        let ezd = at.vel(zb(b)) + lam * at.vel(tb(b));
        let rq = sp.kzp * ez + sp.czp * ezd;
        let r_partials =
            [(at.p(zb(b)), sp.kzp), (at.p(tb(b)), sp.kzp * lam), (at.u(zb(b)), sp.czp), (at.u(tb(b)), sp.czp * lam)];
        sink.apply(&[(at.r(zb(b)), -1.0 / mb), (at.r(tb(b)), -lam / ib)], rq, &r_partials);
        power.dampers_j += sp.czp * ezd * ezd;
    }

    /// Wheelset q of vehicle i, eq 3.13/3.14: creep on both wheels (N = N0 + R_q), rolling
    /// resistance, brake torques on the spin.
    fn wheelset(&self, at: &At, i: usize, q: usize, ctrl_out: &[CtrlOut], pass: &mut Pass) {
        let t = pass.t;
        let c = at.c;
        let (mw, iw, r0) = (c.p.wheelset_mass_kg, c.p.wheelset_inertia_kgm2, c.p.wheel_radius_m);
        // The axle a controller measures had its contact evaluated by the controller, at the
        // same (t, y).
        let measured = c.ctrl[q].filter(|&k| self.ctrls[k].car == i && self.ctrls[k].q == q);
        let computed;
        let ac = match measured {
            Some(k) => &ctrl_out[k].ac,
            None => {
                computed = self.axle_contact(t, at.y, c, q, pass.sink.jac.is_some());
                &computed
            }
        };
        let (v, om) = (ac.v, ac.om);
        let cf = ac.cf;
        let creep_partials: [(usize, f64); 7] = std::array::from_fn(|i| (ac.cols[i], ac.d_force[i]));
        pass.sink.apply(&[(at.r(xw(q)), 2.0 / mw), (at.r(c.om(q)), -2.0 * r0 / iw)], cf.force_n, &creep_partials);
        // Creep power on translation and spin: 2F(V − r0ω) ≤ 0.
        pass.power.creep_j -= 2.0 * cf.force_n * (v - r0 * om);
        // Rolling resistance, eq 4.3 / AREMA, once per wheelset (M_rr = 0).
        let (frr, dfrr) = self.env.rolling.force(c.w_ws_t, v, self.env.eps_coulomb_mps);
        pass.sink.apply(&[(at.r(xw(q)), -1.0 / mw)], frr, &[(at.u(xw(q)), dfrr)]);
        pass.power.resistance_j += frr * v;
        let (tdb, tab, shoe_n) = self.brake_torques(at, i, q, (v, om), ctrl_out, pass);
        pass.power.brakes_j += (tdb + tab) * om;
        if let Some(o) = pass.obs() {
            o.normalized_creep[i][q] = cf.normalized;
            o.creepage[i][q] = (v - r0 * om) / v.abs().max(self.v_low());
            o.axle_load_n[i][q] = ac.n_axle;
            o.axle_speed_mps[i][q] = v;
            o.mu[i][q] = ac.peak_mu;
            o.dynamic_torque_nm[i][q] = tdb;
            o.air_torque_nm[i][q] = tab;
            o.shoe_force_n += shoe_n;
            if q == 0 && !o.cylinder_kpa.is_empty() {
                o.cylinder_kpa[i] = self.env.cylinder_kpa(i, t);
            }
            if i == 0 && q == 0 {
                let b = &self.scenario.braking;
                match b.motor {
                    MotorKind::Dc => o.motor_current_a = Some(tdb / b.dc.axle_torque_per_amp()),
                    MotorKind::Ac => o.excitation_frequency_hz = Some(b.ac.excitation_frequency_hz(tdb, om)),
                }
            }
        }
    }

    /// Aerodynamic drag on the carbody (eq 3.1, 4.5).
    fn aero_drag(&self, at: &At, pass: &mut Pass) {
        let c = at.c;
        if c.drag > 0.0 {
            let v = at.vel(XC);
            pass.sink.apply(
                &[(at.r(XC), -1.0 / c.p.carbody_mass_kg)],
                c.drag * v * v.abs(),
                &[(at.u(XC), 2.0 * c.drag * v.abs())],
            );
            pass.power.resistance_j += c.drag * v * v.abs() * v;
        }
    }

    /// Grade and curvature (eq 2.22) under each body of the vehicle, at its own position.
    fn grade_and_curves(&self, at: &At, pass: &mut Pass) {
        let p = &at.c.p;
        let Pass { sink, power, .. } = pass;
        let mut body = |j: usize, offset: f64, m: f64| {
            let (f, df) = self.env.track.force_at(at.c.x0_m + offset + at.pos(j), m, GRAVITY_MPS2);
            sink.apply(&[(at.r(j), -1.0 / m)], f, &[(at.p(j), df)]);
            power.resistance_j += f * at.vel(j);
        };
        body(XC, 0.0, p.carbody_mass_kg);
        body(xb(0), p.bogie_half_spacing_m, p.bogie_mass_kg);
        body(xb(1), -p.bogie_half_spacing_m, p.bogie_mass_kg);
        for q in 0..at.c.nws {
            body(xw(q), p.wheelset_offset_m(q), p.wheelset_mass_kg);
        }
    }

    /// Coupler from carbody i to carbody i + 1 (eq 3.7/3.8), pitching both at h4. A lumped
    /// vehicle i passes the mass of its [`Loads`] and the coupler its state found; a lumped
    /// vehicle i + 1's state, found for its mass, is left in `next` for its own turn. Whether
    /// it was.
    fn coupler_to_next(
        &self,
        at: &At,
        i: usize,
        lumped: Option<(f64, CouplerForce)>,
        next_state: &mut LumpedState,
        pass: &mut Pass,
    ) -> bool {
        let t = pass.t;
        let next = At { c: &self.cars[i + 1], np: at.np, y: at.y };
        let cp = match lumped {
            Some((_, cp)) => cp,
            None => self.coupler(i, t, at.y),
        };
        // The coupler pulls a multibody vehicle's carbody and pitches it at h4; a lumped one it
        // pulls whole.
        let mut targets = [(0usize, 0.0); 4];
        let mut n_t = 0;
        let mut found = false;
        for (side, sign) in [(at, -1.0), (&next, 1.0)] {
            let p = &side.c.p;
            match &side.c.lumped {
                Some(l) => {
                    let m = match lumped {
                        Some((m, _)) if sign < 0.0 => m,
                        // Vehicle i + 1 (vehicle i is lumped only with its state given).
                        _ => {
                            self.lumped_state(i + 1, l, t, at.y, Some(cp), next_state);
                            found = true;
                            next_state.loads.mass_kg
                        }
                    };
                    targets[n_t] = (side.r(XC), sign / m);
                    n_t += 1;
                }
                None => {
                    targets[n_t] = (side.r(XC), sign / p.carbody_mass_kg);
                    targets[n_t + 1] = (side.r(TC), -sign * p.coupler_height_m / p.carbody_pitch_inertia_kgm2);
                    n_t += 2;
                }
            }
        }
        pass.sink.apply(
            &targets[..n_t],
            cp.force_n,
            &[(at.p(XC), cp.d_disp), (next.p(XC), -cp.d_disp), (at.u(XC), cp.d_rate), (next.u(XC), -cp.d_rate)],
        );
        pass.power.dampers_j += cp.damper_power_w;
        if let Some(o) = pass.obs() {
            o.coupler_force_n[i] = cp.force_n;
        }
        found
    }
}

/// A lumped vehicle's wheel, its couplers' pull and its axles' loads at one (t, y).
#[derive(Default)]
struct LumpedState {
    wheel: Wheel,
    pull: Pull,
    loads: Loads,
    /// The coupler to the vehicle behind, none at the rear: its pull here, and the coupler's
    /// own forces in [`FullModel::coupler_to_next`].
    behind: Option<CouplerForce>,
}
