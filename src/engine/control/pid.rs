//! PID baseline on the same measured output and target as the MRAC (the controller the
//! dissertation argues against, ch. 5.1): `e = r − y_p`, r = u_c(v) × application envelope,
//! `u = K_p·e + K_i·∫e − K_d·ẏ_p,f`, saturated to [0, 1]. The derivative acts on the filtered
//! measurement (no kick when r ramps); the integral stops while u is saturated and e would
//! drive it further (conditional anti-windup, as for the MRAC).
//!
//! The plant seen from u is nearly static (the wheel answers a torque change in milliseconds)
//! with a gain `τ_available/(r0·μN)` that swings from about 0.3 to 3 over the chapter-5
//! adhesion profiles; derivative action adds nothing on a static plant, so it is off by
//! default. The defaults come from a sweep over the four chapter-5 cases (ch5.4.1 and ch5.4.2,
//! DC and AC), K_p ∈ {0.5, 1, 2} × K_i ∈ {20, 60, 200} /s: K_p ≤ 1 with K_i ≤ 60 lets at
//! least one case slide at a μ step (creepage 7–31 %); K_p = 2, K_i = 60 keeps every case
//! below 3 % creepage with tracking RMS 0.005–0.010, and K_i = 200 gains little more while
//! pushing the loop bandwidth towards the wheel's own dynamics.

use super::estimator::Measurement;
use super::mrac::{Arrangement, DesiredOutput};

/// PID gains.
#[derive(Clone, Debug, PartialEq)]
pub struct PidParams {
    /// Proportional gain K_p (-). Default 2.
    pub kp: f64,
    /// Integral gain K_i (1/s). Default 60.
    pub ki: f64,
    /// Derivative gain K_d (s). Default 0.
    pub kd: f64,
    /// Time constant of the derivative's measurement filter (s). Default 0.02.
    pub derivative_filter_s: f64,
    /// Desired output u_c(v), as for the MRAC.
    pub desired: DesiredOutput,
    /// Which axles a controller measures and drives.
    pub arrangement: Arrangement,
    /// Rounding of the saturation corners (-). Default 0.01.
    pub saturation_rounding: f64,
    /// How y_p is measured: as the MRAC's default ([`Measurement::Calibrated`]) or ideal.
    /// The PID has no estimator states; `Estimated` reads as `Calibrated` (the request layer
    /// refuses it).
    pub measurement: Measurement,
}

impl Default for PidParams {
    fn default() -> Self {
        Self {
            kp: 2.0,
            ki: 60.0,
            kd: 0.0,
            derivative_filter_s: 0.02,
            desired: DesiredOutput::default(),
            arrangement: Arrangement::PerAxle,
            saturation_rounding: 0.01,
            measurement: Measurement::Calibrated,
        }
    }
}

/// Variables of a PID controller.
pub mod var {
    /// Integral of the error.
    pub const I: usize = 0;
    /// Filtered measurement for the derivative.
    pub const Q: usize = 1;
    /// Target r.
    pub const R: usize = 2;
    /// Plant output y_p.
    pub const YP: usize = 3;
    /// Number of variables.
    pub const N: usize = 4;
}

/// One evaluation: command, rates of [I, Q], partials.
#[derive(Clone, Debug)]
pub struct PidRates {
    /// Unsaturated command.
    pub u: f64,
    /// Saturated command.
    pub u_sat: f64,
    /// ∂u_sat/∂(variables).
    pub d_usat: [f64; var::N],
    /// Rates of [I, Q].
    pub rates: [f64; 2],
    /// ∂rate/∂(variables).
    pub partials: [[f64; var::N]; 2],
}

impl PidParams {
    fn mrac_like_saturation(&self) -> super::MracParams {
        super::MracParams { saturation_rounding: self.saturation_rounding, ..super::MracParams::default() }
    }

    fn command(&self, z: &[f64; var::N]) -> (f64, [f64; var::N]) {
        use var::*;
        let e = z[R] - z[YP];
        let tf = self.derivative_filter_s;
        let u = self.kp * e + self.ki * z[I] - self.kd * (z[YP] - z[Q]) / tf;
        let mut du = [0.0; N];
        du[R] = self.kp;
        du[YP] = -self.kp - self.kd / tf;
        du[I] = self.ki;
        du[Q] = self.kd / tf;
        (u, du)
    }

    /// (u, u_sat, rates) at z.
    pub fn values(&self, z: &[f64; var::N]) -> (f64, f64, [f64; 2]) {
        use var::*;
        let sat = self.mrac_like_saturation();
        let (u, _) = self.command(z);
        let (u_sat, _, _) = sat.saturate(u);
        let e = z[R] - z[YP];
        // Integrate while inside, or when e brings u back from saturation.
        let inward = if u > 0.5 { -e } else { e };
        let gate = sat.inside(u) + (1.0 - sat.inside(u)) * 0.5 * (1.0 + (inward / 1e-4).tanh());
        (u, u_sat, [e * gate, (z[YP] - z[Q]) / self.derivative_filter_s])
    }

    /// Evaluates; with `partials`, also the partials (only a Jacobian pass needs them).
    pub fn rates_with(&self, z: &[f64; var::N], partials: bool) -> PidRates {
        if partials {
            return self.rates(z);
        }
        let (u, u_sat, rates) = self.values(z);
        PidRates { u, u_sat, d_usat: [0.0; var::N], rates, partials: [[0.0; var::N]; 2] }
    }

    /// Evaluates with partials (central differences of [`Self::values`]; analytic for u_sat).
    pub fn rates(&self, z: &[f64; var::N]) -> PidRates {
        let (u, u_sat, rates) = self.values(z);
        let (_, du) = self.command(z);
        let (_, slope, _) = self.mrac_like_saturation().saturate(u);
        let d_usat = du.map(|d| slope * d);
        let mut partials = [[0.0; var::N]; 2];
        for v in 0..var::N {
            let h = 1e-7 * z[v].abs().max(1.0);
            let (mut zp, mut zm) = (*z, *z);
            zp[v] += h;
            zm[v] -= h;
            let (rp, rm) = (self.values(&zp).2, self.values(&zm).2);
            for i in 0..2 {
                partials[i][v] = (rp[i] - rm[i]) / (2.0 * h);
            }
        }
        PidRates { u, u_sat, d_usat, rates, partials }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn integrates_error_and_stops_in_saturation() {
        let p = PidParams { kp: 0.5, ki: 20.0, ..PidParams::default() };
        let z = [0.01, 0.5, 0.7, 0.5];
        let (u, _, r) = p.values(&z);
        assert!((u - (0.5 * 0.2 + 20.0 * 0.01)).abs() < 1e-12);
        assert!((r[0] - 0.2).abs() < 1e-9);
        // Saturated high with e > 0 (wants more): integral frozen.
        let z = [0.2, 0.5, 0.7, 0.5];
        assert!(p.values(&z).2[0].abs() < 1e-9);
        // Saturated high with e < 0: integral runs down.
        let z = [0.2, 0.5, 0.4, 0.5];
        assert!(p.values(&z).2[0] < 0.0);
    }
}
