//! Brake torques on a wheelset's spin equation (ch. 2.3.2, 2.3.3, 4.2.3, 4.2.4): the dynamic
//! brake of a locomotive axle under its notch, torque ramp or controller, and the air brake.

use super::super::forces::Sink;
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

    /// Air-brake torque (N·m, opposing rotation) with ∂/∂ω and ∂/∂V.
    fn air_torque(&self, v: f64, omega: f64, r0: f64) -> (f64, f64, f64) {
        match &self.scenario.braking.air_brake {
            None => (0.0, 0.0, 0.0),
            Some(ab) => {
                let (tq, dtq) = ab.schedule(v);
                let th = (omega * r0 / self.env.eps_coulomb_mps).tanh();
                (tq * th, tq * (1.0 - th * th) * r0 / self.env.eps_coulomb_mps, dtq * th)
            }
        }
    }

    /// Applies axle q's brake torques to its spin row; returns the dynamic and the air-brake
    /// torque (N·m, opposing rotation).
    pub(super) fn brake_torques(
        &self,
        at: &At,
        q: usize,
        t: f64,
        (v, om): (f64, f64),
        ctrl_out: &[CtrlOut],
        sink: &mut Sink,
    ) -> (f64, f64) {
        let c = at.c;
        let p = &c.p;
        let (iw, r0) = (p.wheelset_inertia_kgm2, p.wheel_radius_m);
        let omr = at.r(c.om(q));
        let om_col = at.u(c.om(q));
        let (tab, dtab_w, dtab_v) = self.air_torque(v, om, r0);
        let ftq = self.dist(Target::BrakingTorque, t);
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
        (tdb, tab)
    }
}
