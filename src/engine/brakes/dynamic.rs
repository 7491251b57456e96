//! Dynamic brakes: DC motors with a current limit, AC induction motors with torque and power
//! limits (physics.md §5).

use crate::engine::smooth::{smin, CORNER};
use crate::engine::units::{mps_to_kmh, KMH_PER_MPS};

/// Which traction motors the locomotives have.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum MotorKind {
    /// DC series motors: torque `k_t·gear·i`, current limited by `i_max(v)`.
    Dc,
    /// AC induction motors: torque linear in slip, limited by torque and power.
    Ac,
}

/// DC traction motor on one axle (ch. 2.3.2.1, 5.3.1.1).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DcMotor {
    /// Motor torque constant, k_t (N·m/A). Ch. 5.3.1.1: 15.
    pub torque_constant_nm_per_a: f64,
    /// Gear ratio, axle to motor (-). Ch. 5.3.1: 5.19.
    pub gear_ratio: f64,
    /// Peak current of the `i_max(v)` curve (A). Figure 5.4: 552.3.
    pub peak_current_a: f64,
    /// Below this speed the current limit fades linearly to zero, voltage limited (km/h).
    /// Stand-in for Figure 5.4: 35.
    pub fade_below_kmh: f64,
    /// Above this speed the current limit falls as 1/v, commutator limited (km/h). Stand-in: 60.
    pub commutator_above_kmh: f64,
    /// Rounding of the curve's corners, ε of [`crate::engine::smooth`] (-). Default 0.02.
    pub corner_rounding: f64,
}

impl Default for DcMotor {
    fn default() -> Self {
        Self {
            torque_constant_nm_per_a: 15.0,
            gear_ratio: 5.19,
            peak_current_a: 552.3,
            fade_below_kmh: 35.0,
            commutator_above_kmh: 60.0,
            corner_rounding: CORNER,
        }
    }
}

impl DcMotor {
    /// `shape(v)` of the stand-in `i_max(v) = peak·shape(v)` and d shape/dv (v in km/h, ≥ 0):
    /// `min(v/v_fade, 1, v_comm/v)` with its corners rounded ([`crate::engine::smooth`]).
    pub fn shape(&self, v_kmh: f64) -> (f64, f64) {
        let v = v_kmh.abs().max(1e-9);
        let (hi, d_hi) = (self.commutator_above_kmh / v, -self.commutator_above_kmh / (v * v));
        let (inner, _, di_hi) = smin(1.0, hi, self.corner_rounding);
        let (outer, do_lo, do_in) = smin(v / self.fade_below_kmh, inner, self.corner_rounding);
        if outer <= 0.0 {
            return (0.0, 0.0);
        }
        (outer, do_lo / self.fade_below_kmh + do_in * di_hi * d_hi)
    }

    /// Axle torque per ampere (N·m/A).
    pub fn axle_torque_per_amp(&self) -> f64 {
        self.torque_constant_nm_per_a * self.gear_ratio
    }

    /// Largest axle braking torque available at axle speed `v_mps` = r0·ω, signed to oppose
    /// rotation, with its derivative in v (N·m, N·m·s/m).
    pub fn available_torque(&self, v_mps: f64) -> (f64, f64) {
        let (s, ds) = self.shape(mps_to_kmh(v_mps));
        let k = self.axle_torque_per_amp() * self.peak_current_a;
        (k * s * v_mps.signum(), k * ds * KMH_PER_MPS)
    }
}

/// AC induction traction motor on one axle (ch. 2.3.2.2, 5.3.1.1, eq 2.17–2.19).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AcMotor {
    /// Gear ratio, axle to motor (-). Ch. 5.3.1: 5.19.
    pub gear_ratio: f64,
    /// Continuous axle torque limit (N·m). Eq 4.7: 43,000.
    pub max_axle_torque_nm: f64,
    /// Power limit per axle (W). Eq 4.6: 638,000.
    pub max_power_w: f64,
    /// Motor torque at `rated_slip` (N·m). Ch. 5.3.1.1: 8,258 (= 43 kN·m / 5.19).
    pub rated_motor_torque_nm: f64,
    /// Slip magnitude at which the motor gives `rated_motor_torque_nm` (-). Figure 5.3: 0.05.
    pub rated_slip: f64,
    /// Poles of the motor (-). Ch. 2.3.2.2: 4.
    pub poles: f64,
    /// Below this axle speed the brake fades linearly to zero (km/h). Stand-in: 3.
    pub fade_below_kmh: f64,
    /// Rounding of the torque curve's corners, ε of [`crate::engine::smooth`] (-). Default 0.02.
    pub corner_rounding: f64,
}

impl Default for AcMotor {
    fn default() -> Self {
        Self {
            gear_ratio: 5.19,
            max_axle_torque_nm: 43_000.0,
            max_power_w: 638_000.0,
            rated_motor_torque_nm: 8_258.0,
            rated_slip: 0.05,
            poles: 4.0,
            fade_below_kmh: 3.0,
            corner_rounding: CORNER,
        }
    }
}

impl AcMotor {
    /// Largest axle braking torque at wheel spin ω (rad/s) for a wheel of radius r0,
    /// `min(τ_max, P_max/ω)` with the low-speed fade, signed to oppose rotation, and dτ/dω.
    pub fn available_torque(&self, omega: f64, r0: f64) -> (f64, f64) {
        let w = omega.abs().max(1e-9);
        // min(τ_max, P/ω) and the fade min(1, v/v_fade), corners rounded.
        let t_max = self.max_axle_torque_nm;
        let (lim, _, d_lim_p) = smin(1.0, self.max_power_w / (t_max * w), self.corner_rounding);
        let d_lim = d_lim_p * (-self.max_power_w / (t_max * w * w));
        let k = r0 * KMH_PER_MPS / self.fade_below_kmh;
        let (fade, _, d_fade_v) = smin(1.0, w * k, self.corner_rounding);
        if fade <= 0.0 {
            return (0.0, 0.0);
        }
        let tq = t_max * lim * fade;
        let dtq = t_max * (d_lim * fade + lim * d_fade_v * k);
        (tq * omega.signum(), dtq)
    }

    /// Slip `s = (ω_s − ω_r)/ω_s` that gives an axle braking torque (negative while braking;
    /// linear torque–slip line).
    pub fn slip_for_torque(&self, axle_torque_nm: f64) -> f64 {
        -self.rated_slip * axle_torque_nm / self.gear_ratio / self.rated_motor_torque_nm
    }

    /// Excitation frequency f_e = (poles/2)·ω_s/(2π) for an axle torque at wheel spin ω (Hz);
    /// ω_s = ω_r/(1 − s), ω_r = gear·ω (eq 2.17–2.19).
    pub fn excitation_frequency_hz(&self, axle_torque_nm: f64, omega: f64) -> f64 {
        let s = self.slip_for_torque(axle_torque_nm);
        let omega_s = self.gear_ratio * omega / (1.0 - s);
        self.poles / 2.0 * omega_s / (2.0 * std::f64::consts::PI)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::engine::units::kmh_to_mps;

    #[test]
    fn dc_peak_torques_match_chapter_four() {
        let m = DcMotor::default();
        let peak = m.available_torque(kmh_to_mps(50.0)).0;
        assert!((peak - 43_000.0).abs() < 100.0, "{peak}");
        let p: Vec<f64> = super::super::NOTCH_FRACTIONS.iter().map(|p| p * peak / 1000.0).collect();
        assert!((p[0] - 20.9).abs() < 0.1 && (p[1] - 25.1).abs() < 0.1, "{p:?}");
        assert_eq!(m.available_torque(0.0).0, 0.0);
    }

    #[test]
    fn ac_power_crossover_near_27_kmh() {
        let m = AcMotor::default();
        let w_cross = m.max_power_w / m.max_axle_torque_nm;
        let v = mps_to_kmh(w_cross * 0.5);
        assert!((v - 27.0).abs() < 0.5, "crossover at {v} km/h");
        let below = m.available_torque(w_cross * 0.999, 0.5).0;
        let above = m.available_torque(w_cross * 1.001, 0.5).0;
        assert!((below - above).abs() < 100.0);
        assert!(m.slip_for_torque(43_000.0) < -0.049);
    }
}
