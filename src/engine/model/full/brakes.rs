//! Brake torques on a wheelset's spin equation (ch. 2.3.2, 2.3.3, 4.2.3, 4.2.4): the dynamic
//! brake of a locomotive axle under its notch, torque ramp or controller, and the air brake.

use super::super::forces::Pass;
use super::evaluate::At;
use super::{xw, CtrlOut, FullModel};
use crate::engine::brakes::MotorKind;
use crate::engine::disturbance::Target;
use crate::engine::scenario::Control;
use crate::engine::vehicle::VehicleKind;

impl FullModel {
    /// Torque the motor can give at spin ω (N·m, opposing rotation) and its dτ/dω.
    fn available_torque(&self, omega: f64, r0: f64) -> (f64, f64) {
        let b = &self.scenario.braking;
        match b.motor {
            MotorKind::Dc => {
                let (tq, dv) = b.dc.available_torque(omega * r0);
                (tq, dv * r0)
            }
            MotorKind::Ac => b.ac.available_torque(omega, r0),
        }
    }

    /// Friction-brake torque of vehicle i's wheelset, the seed's schedule plus the shoes of the
    /// automatic air brake (N·m, opposing rotation), with ∂/∂ω and ∂/∂V, and the shoe's
    /// retarding force at the tread (N) for the report.
    fn air_torque(&self, i: usize, t: f64, v: f64, omega: f64, r0: f64) -> (f64, f64, f64, f64) {
        let eps = self.env.eps_coulomb_mps;
        let fn_n = self.env.shoe_normal_n(i, t);
        let ab = self.scenario.braking.air_brake.as_ref();
        if ab.is_none() && fn_n <= 0.0 {
            // No friction brake on this wheelset: skip the smoothing's tanh.
            return (0.0, 0.0, 0.0, 0.0);
        }
        let th = (omega * r0 / eps).tanh();
        let dth = (1.0 - th * th) * r0 / eps;
        let (mut tq, mut d_om, mut d_v) = (0.0, 0.0, 0.0);
        if let Some(ab) = ab {
            let (a, da) = ab.schedule(v);
            tq += a * th;
            d_om += a * dth;
            d_v += da * th;
        }
        let mut shoe_n = 0.0;
        if fn_n > 0.0 {
            // μ_s(V) F_n r against the tread speed r0|ω|, smoothed through standstill as the
            // seed's torque is, so a locked wheel holds at the shoe's static friction.
            let (ret, dret) = self.env.air[i].retarding_n(fn_n, (omega * r0).abs());
            tq += ret * r0 * th;
            d_om += ret * r0 * dth + dret * r0 * r0 * omega.signum() * th;
            shoe_n = ret * th.abs();
        }
        (tq, d_om, d_v, shoe_n)
    }

    /// Applies axle q's brake torques to its spin row; returns the dynamic and the friction-brake
    /// torque (N·m, opposing rotation) and the shoe's retarding force (N).
    pub(super) fn brake_torques(
        &self,
        at: &At,
        i: usize,
        q: usize,
        (v, om): (f64, f64),
        ctrl_out: &[CtrlOut],
        pass: &mut Pass,
    ) -> (f64, f64, f64) {
        let (t, sink) = (pass.t, &mut *pass.sink);
        let c = at.c;
        let p = &c.p;
        let (iw, r0) = (p.wheelset_inertia_kgm2, p.wheel_radius_m);
        let omr = at.r(c.om(q));
        let om_col = at.u(c.om(q));
        let (tab, dtab_w, dtab_v, shoe_n) = self.air_torque(i, t, v, om, r0);
        let ftq = self.dist(Target::BrakingTorque, t) * if self.scenario.braking.dynamic_brake { 1.0 } else { 0.0 };
        let ramp = match self.scenario.braking.control {
            Control::TorqueRamp { rate_nm_per_s } => {
                Some(rate_nm_per_s * (t - self.scenario.braking.application.delay_s).max(0.0))
            }
            _ => None,
        };
        let tdb = match (p.kind, c.ctrl[q], self.scenario.braking.control.notch_fraction()) {
            (VehicleKind::Locomotive, None, None) if ramp.is_some() => {
                // Signed to oppose rotation, smoothly through standstill like the air brake.
                let th = (om * r0 / self.env.eps_coulomb_mps).tanh();
                let tq = ramp.unwrap_or(0.0);
                sink.apply(
                    &[(omr, -1.0 / iw)],
                    tq * th + tab,
                    &[(om_col, tq * (1.0 - th * th) * r0 / self.env.eps_coulomb_mps + dtab_w), (at.u(xw(q)), dtab_v)],
                );
                tq * th
            }
            (VehicleKind::Locomotive, Some(k), _) => {
                let (avail, davail) = self.available_torque(om, r0);
                let (avail, davail) = (ftq * avail, ftq * davail);
                let out = &ctrl_out[k];
                let mut partials = [(0usize, 0.0); 12];
                partials[0] = (om_col, out.u_sat * davail + dtab_w);
                partials[1] = (at.u(xw(q)), dtab_v);
                for (dst, &(col, d)) in partials[2..].iter_mut().zip(&out.d_usat) {
                    *dst = (col, d * avail);
                }
                sink.apply(&[(omr, -1.0 / iw)], out.u_sat * avail + tab, &partials);
                out.u_sat * avail
            }
            (VehicleKind::Locomotive, None, Some(p_notch)) => {
                let (avail, davail) = self.available_torque(om, r0);
                let (avail, davail) = (ftq * avail, ftq * davail);
                let cmd = self.scenario.braking.application.factor(t) * p_notch;
                sink.apply(
                    &[(omr, -1.0 / iw)],
                    cmd * avail + tab,
                    &[(om_col, cmd * davail + dtab_w), (at.u(xw(q)), dtab_v)],
                );
                cmd * avail
            }
            _ => {
                sink.apply(&[(omr, -1.0 / iw)], tab, &[(om_col, dtab_w), (at.u(xw(q)), dtab_v)]);
                0.0
            }
        };
        (tdb, tab, shoe_n)
    }
}
