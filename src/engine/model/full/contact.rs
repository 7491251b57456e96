//! One axle's wheel–rail contact (eq 2.2–2.13, 5.2): normal load from the primary suspension
//! (eq 3.13), regularized creepage, μ under the axle at the wheel's slip velocity (falling
//! friction, [`crate::engine::contact::friction`]), and the Kalker creep force, each with the
//! partials the Jacobian needs.

use super::{tb, xw, zb, AxleContact, Car, FullModel};
use crate::engine::adhesion::AdhesionAt;
use crate::engine::contact::creep_force_with;
use crate::engine::disturbance::Target;

impl FullModel {
    /// Contact of axle q of car c: normal load, creepage, μ, creep force and, with `partials`
    /// (a Jacobian pass), the creep force's partials; without, those are zero.
    pub(super) fn axle_contact(&self, t: f64, y: &[f64], c: &Car, q: usize, partials: bool) -> AxleContact {
        let np = self.n_pos;
        let p = &c.p;
        let k = p.axles_per_bogie;
        let (b, j) = (q / k, q % k);
        let lam = p.axle_lever_m(j);
        let fp = self.dist(Target::PrimarySuspension, t);
        let (kzp, czp) = (2.0 * fp * p.primary_stiffness_z_n_per_m, 2.0 * fp * p.primary_damping_z_ns_per_m);
        let cols = [
            np + c.u_off + xw(q),
            np + c.u_off + c.om(q),
            c.p_off + xw(q),
            c.p_off + zb(b),
            c.p_off + tb(b),
            np + c.u_off + zb(b),
            np + c.u_off + tb(b),
        ];
        let rq = kzp * (y[cols[3]] + lam * y[cols[4]]) + czp * (y[cols[5]] + lam * y[cols[6]]);
        let n_axle = c.n0_n + rq;
        let (v, om) = (y[cols[0]], y[cols[1]]);
        let track_x = c.x0_m + p.wheelset_offset_m(q) + y[cols[2]];
        let peak = self.env.adhesion.at(t, track_x, v);
        // Chapter-6 disturbances of what the contact sees: creepage and normal load.
        let (fx, fn_) = (self.dist(Target::LongitudinalCreepage, t), self.dist(Target::NormalLoad, t));
        let r0 = p.wheel_radius_m;
        let creepage = self.creepage(v, om, r0);
        let (xi, dxi_v, dxi_w) = (fx * creepage.0, fx * creepage.1, fx * creepage.2);
        // The friction left at the slip velocity the contact sees, w = fx·(V − r0·ω).
        let (ratio, d_ratio) = self.env.friction.ratio(fx * (v - r0 * om));
        let mu = AdhesionAt {
            mu: peak.mu * ratio,
            d_position: peak.d_position * ratio,
            d_speed: peak.d_speed * ratio + peak.mu * d_ratio * fx,
        };
        let d_mu_d_omega = -peak.mu * d_ratio * fx * r0;
        let cf = creep_force_with(&self.env.ellipse, xi, 0.5 * fn_ * n_axle, mu.mu, partials);
        let d_load = [kzp, kzp * lam, czp, czp * lam];
        if !partials {
            let (d_force, d_norm) = ([0.0; 7], [0.0; 7]);
            return AxleContact {
                n_axle,
                v,
                om,
                mu,
                peak_mu: peak.mu,
                d_mu_d_omega,
                cf,
                cols,
                d_force,
                d_norm,
                d_load,
                creepage,
            };
        }
        let dr = [fn_ * kzp, fn_ * kzp * lam, fn_ * czp, fn_ * czp * lam];
        let (fl, nl) = (0.5 * cf.d_force_d_load, 0.5 * cf.d_norm_d_load);
        let d_force = [
            cf.d_force_d_creepage * dxi_v + cf.d_force_d_mu * mu.d_speed,
            cf.d_force_d_creepage * dxi_w + cf.d_force_d_mu * d_mu_d_omega,
            cf.d_force_d_mu * mu.d_position,
            fl * dr[0],
            fl * dr[1],
            fl * dr[2],
            fl * dr[3],
        ];
        let d_norm = [
            cf.d_norm_d_creepage * dxi_v + cf.d_norm_d_mu * mu.d_speed,
            cf.d_norm_d_creepage * dxi_w + cf.d_norm_d_mu * d_mu_d_omega,
            cf.d_norm_d_mu * mu.d_position,
            nl * dr[0],
            nl * dr[1],
            nl * dr[2],
            nl * dr[3],
        ];
        AxleContact { n_axle, v, om, mu, peak_mu: peak.mu, d_mu_d_omega, cf, cols, d_force, d_norm, d_load, creepage }
    }

    /// Regularized creepage ξ = (V − r0ω)/√(V² + v_low²) with ∂ξ/∂V and ∂ξ/∂ω.
    pub(super) fn creepage(&self, v: f64, omega: f64, r0: f64) -> (f64, f64, f64) {
        let vl = self.v_low();
        let d = (v * v + vl * vl).sqrt();
        let num = v - r0 * omega;
        (num / d, 1.0 / d - num * v / (d * d * d), -r0 / d)
    }
}
