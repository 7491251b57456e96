//! Model Reference Adaptive Control with the MIT rule (eq 2.23–2.28; physics.md §6).
//!
//! Plant output y_p: the controlled axle's normalized creep force F_cr/(μN). Command
//! `u = φ₁·r − φ₂·y_p`, saturated to [0, 1], is the fraction of the motor's available torque
//! (DC: of `i_max(v)`; AC: of the torque/power limit). The reference input r is the desired
//! output u_c(v) scaled by the brake application envelope, so the reference model ramps in
//! with the brake. Reference model `G_m = b_m/(s² + a₁ₘ s + a₀ₘ)`, `a₀ₘ = b_m = ω_n²`,
//! `a₁ₘ = 2ζω_n` (ch. 2.4; chapter 5 prints 2ζ/ω_n and 1/ω_n², a slip). Sensitivity filter
//! `F(s) = (a₁ₘ s + a₀ₘ)/(s² + a₁ₘ s + a₀ₘ)`; `dφ₁/dt = −γ·e·F[r]`, `dφ₂/dt = +γ·e·F[y_p]`,
//! `e = y_p − y_m`. Anti-windup is conditional: while u is saturated, adaptation that would
//! drive u further into saturation is stopped, adaptation that brings it back is kept. (Freezing
//! all adaptation in saturation deadlocks: gains wound up while the motor was power limited
//! would hold u at 1 when μ then falls and the wheel heads for lock-up.)
//!
//! Controller states, in the solver's split form: positions `[y_m, q₁, q₂]` (reference
//! output and the two filter states) whose rates are the first three rate states
//! `[ẏ_m, q̇₁, q̇₂, φ₁, φ₂]`.

use super::estimator::Measurement;
use crate::engine::smooth::{smax, smin};
use crate::engine::units::{mps_to_kmh, KMH_PER_MPS};

/// Which axles one controller measures and drives.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize, utoipa::ToSchema)]
#[serde(rename_all = "snake_case")]
pub enum Arrangement {
    /// Every locomotive axle has its own controller measuring itself (the default: under
    /// braking the trailing axles are unloaded and would otherwise sit nearest lock-up).
    PerAxle,
    /// The dissertation's arrangement (ch. 5.3.3): one controller per locomotive measures the
    /// first wheelset and drives all axles with its command.
    FirstAxle,
}

/// Desired normalized creep force against speed, u_c(v): stand-in for Figure 5.11.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DesiredOutput {
    /// Value at and below `low_kmh` (-). Stand-in: 0.75 (a design factor below 1).
    pub at_low: f64,
    /// Value at and above `high_kmh` (-). Stand-in: 0.55.
    pub at_high: f64,
    /// Speed up to which `at_low` holds (km/h). Stand-in: 40.
    pub low_kmh: f64,
    /// Speed from which `at_high` holds (km/h). Stand-in: 90.
    pub high_kmh: f64,
}

impl Default for DesiredOutput {
    fn default() -> Self {
        Self { at_low: 0.75, at_high: 0.55, low_kmh: 40.0, high_kmh: 90.0 }
    }
}

impl DesiredOutput {
    /// u_c at a speed (m/s) and du_c/dv (s/m); linear between the two speeds, corners rounded.
    pub fn at(&self, v_mps: f64) -> (f64, f64) {
        let v = mps_to_kmh(v_mps);
        let slope = (self.at_high - self.at_low) / (self.high_kmh - self.low_kmh);
        let line = self.at_low + slope * (v - self.low_kmh);
        let (lo, hi) = (self.at_low.min(self.at_high), self.at_low.max(self.at_high));
        let eps = 0.02 * (hi - lo).max(1e-3);
        let (a, da, _) = smin(line, hi, eps);
        let (b, db, _) = smax(a, lo, eps);
        (b, db * da * slope * KMH_PER_MPS)
    }
}

/// Controller gains and design.
#[derive(Clone, Debug, PartialEq)]
pub struct MracParams {
    /// Adaptation gain γ (-). Ch. 5.3.3: 500.
    pub gamma: f64,
    /// Reference-model natural frequency ω_n (rad/s). Ch. 5.3.3: 5.
    pub omega_n_rad_s: f64,
    /// Reference-model damping ratio ζ (-). Ch. 5.3.3: 0.7.
    pub zeta: f64,
    /// Desired output u_c(v).
    pub desired: DesiredOutput,
    /// Which axles a controller measures and drives.
    pub arrangement: Arrangement,
    /// Initial feedforward gain φ₁ (-). Default 1: the first command is u_c itself.
    pub initial_phi1: f64,
    /// Initial feedback gain φ₂ (-). Default 1. The dissertation gives no initial gains. The MIT
    /// rule matches the reference model along a whole line of (φ₁, φ₂) pairs, so without
    /// persistent excitation φ₂ keeps roughly its start. From 0 it drifted to −0.08 on the
    /// chapter-5 cases, and a negative φ₂ raises the command when creep saturates: at a sixfold
    /// fall of μ the DC axle then reached 5.08 % creepage (a slide by api.md's rule). From 1 the
    /// command falls the moment y_p saturates; that case peaks at 4.1 %.
    pub initial_phi2: f64,
    /// Rounding of the saturation corners at u = 0 and 1 (-). Default 0.01.
    pub saturation_rounding: f64,
    /// How y_p is measured. Default: calibrated (N/S_T through the calibration curve with the
    /// axle's own torque/creep slope, see [`Measurement::Calibrated`]). `Estimated` adds the
    /// online S_T estimate and its transients at 40–190 times the solver steps; `Ideal` reads
    /// the true F_cr/(μN), which no locomotive can (docs/study.md).
    pub measurement: Measurement,
}

impl Default for MracParams {
    fn default() -> Self {
        Self {
            gamma: 500.0,
            omega_n_rad_s: 5.0,
            zeta: 0.7,
            desired: DesiredOutput::default(),
            arrangement: Arrangement::PerAxle,
            initial_phi1: 1.0,
            initial_phi2: 1.0,
            saturation_rounding: 0.01,
            measurement: Measurement::Calibrated,
        }
    }
}

/// Index of each controller variable in [`MracRates::partials`].
pub mod var {
    /// Reference output y_m.
    pub const YM: usize = 0;
    /// Filter state of F[r].
    pub const Q1: usize = 1;
    /// Filter state of F[y_p].
    pub const Q2: usize = 2;
    /// dy_m/dt.
    pub const YM_D: usize = 3;
    /// dq₁/dt.
    pub const Q1_D: usize = 4;
    /// dq₂/dt.
    pub const Q2_D: usize = 5;
    /// φ₁.
    pub const PHI1: usize = 6;
    /// φ₂.
    pub const PHI2: usize = 7;
    /// Reference input r.
    pub const R: usize = 8;
    /// Plant output y_p.
    pub const YP: usize = 9;
    /// Number of variables.
    pub const N: usize = 10;

    /// The controller's position-like states in the model's state vector: y_m, q₁, q₂, the
    /// variables `0..POSITIONS` in this order, each the integral of a rate state.
    pub const POSITIONS: usize = 3;
    /// The controller's rate states in the model's state vector: ẏ_m, q̇₁, q̇₂, φ₁, φ₂, the
    /// variables `POSITIONS..POSITIONS + RATES` in this order (a state estimator's, if any,
    /// follow them).
    pub const RATES: usize = 5;

    /// Where variable `v` (a rate state) sits in the controller's block of rate states.
    pub const fn rate(v: usize) -> usize {
        v - POSITIONS
    }
}

/// One evaluation of a controller: its command and the rates of its five rate states, with
/// partials in the variables of [`var`].
#[derive(Clone, Debug)]
pub struct MracRates {
    /// Unsaturated command u.
    pub u: f64,
    /// Saturated command in [0, 1].
    pub u_sat: f64,
    /// ∂u_sat/∂(variables).
    pub d_usat: [f64; var::N],
    /// Rates of [ẏ_m, q̇₁, q̇₂, φ₁, φ₂].
    pub rates: [f64; 5],
    /// ∂rate_i/∂(variables).
    pub partials: [[f64; var::N]; 5],
}

impl MracParams {
    /// a₁ₘ = 2ζω_n.
    pub fn a1m(&self) -> f64 {
        2.0 * self.zeta * self.omega_n_rad_s
    }
    /// a₀ₘ = b_m = ω_n².
    pub fn a0m(&self) -> f64 {
        self.omega_n_rad_s * self.omega_n_rad_s
    }

    /// Saturation to [0, 1] with rounded corners: value, first and second derivative.
    pub fn saturate(&self, u: f64) -> (f64, f64, f64) {
        let eps = self.saturation_rounding;
        if eps == 0.0 {
            return if (0.0..=1.0).contains(&u) { (u, 1.0, 0.0) } else { (u.clamp(0.0, 1.0), 0.0, 0.0) };
        }
        let d1 = u - 1.0;
        let r1 = (d1 * d1 + eps * eps).sqrt();
        let a = 0.5 * (u + 1.0 - r1);
        let da = 0.5 * (1.0 - d1 / r1);
        let dda = -0.5 * eps * eps / (r1 * r1 * r1);
        let r2 = (a * a + eps * eps).sqrt();
        let b = 0.5 * (a + r2);
        let db = 0.5 * (1.0 + a / r2);
        let ddb = 0.5 * eps * eps / (r2 * r2 * r2);
        (b, db * da, ddb * da * da + db * dda)
    }

    /// 1 for u in [0, 1], falling smoothly (C¹, cubic) to exactly 0 at one rounding width
    /// outside: the anti-windup gate. (The hyperbolic saturation's own slope decays only as
    /// ε²/u², which would leak adaptation through long saturated stretches.)
    pub fn inside(&self, u: f64) -> f64 {
        let w = self.saturation_rounding.max(1e-9);
        let out = if u > 1.0 {
            (u - 1.0) / w
        } else if u < 0.0 {
            -u / w
        } else {
            0.0
        };
        if out >= 1.0 {
            0.0
        } else {
            1.0 - out * out * (3.0 - 2.0 * out)
        }
    }

    /// Command and rates at the variables `z` (indexed by [`var`]): (u, u_sat, rates).
    pub fn values(&self, z: &[f64; var::N]) -> (f64, f64, [f64; 5]) {
        use var::*;
        let (a1, a0, bm, g) = (self.a1m(), self.a0m(), self.a0m(), self.gamma);
        let u = z[PHI1] * z[R] - z[PHI2] * z[YP];
        let (u_sat, _, _) = self.saturate(u);
        let slope = self.inside(u);
        let e = z[YP] - z[YM];
        let fr = a1 * z[Q1_D] + a0 * z[Q1];
        let fy = a1 * z[Q2_D] + a0 * z[Q2];
        // Adaptation moves u at −γ·e·(r·F[r] + y_p·F[y_p]); in saturation keep it only when it
        // points back inside. `slope` is 1 inside [0, 1] and exactly 0 beyond the rounding.
        let toward_inside = if u > 0.5 { e * (z[R] * fr + z[YP] * fy) } else { -e * (z[R] * fr + z[YP] * fy) };
        let inward = 0.5 * (1.0 + (toward_inside / ANTI_WINDUP_WIDTH).tanh());
        let gate = slope + (1.0 - slope) * inward;
        let rates = [
            bm * z[R] - a1 * z[YM_D] - a0 * z[YM],
            z[R] - a1 * z[Q1_D] - a0 * z[Q1],
            z[YP] - a1 * z[Q2_D] - a0 * z[Q2],
            -g * e * fr * gate,
            g * e * fy * gate,
        ];
        (u, u_sat, rates)
    }

    /// The anti-windup gate [`Self::inside`] and its derivative d/du (1/unit of u).
    fn inside_with_slope(&self, u: f64) -> (f64, f64) {
        let w = self.saturation_rounding.max(1e-9);
        let (out, d_out) = if u > 1.0 {
            ((u - 1.0) / w, 1.0 / w)
        } else if u < 0.0 {
            (-u / w, -1.0 / w)
        } else {
            (0.0, 0.0)
        };
        if out >= 1.0 {
            (0.0, 0.0)
        } else {
            (1.0 - out * out * (3.0 - 2.0 * out), -6.0 * out * (1.0 - out) * d_out)
        }
    }

    /// Evaluates the controller; with `partials`, also the partials of its rates and of u_sat
    /// (analytic). Without, they are left zero: only a Jacobian pass needs them.
    pub fn rates_with(&self, z: &[f64; var::N], partials: bool) -> MracRates {
        if partials {
            return self.rates(z);
        }
        let (u, u_sat, rates) = self.values(z);
        MracRates { u, u_sat, d_usat: [0.0; var::N], rates, partials: [[0.0; var::N]; 5] }
    }

    /// Evaluates the controller with the analytic partials of its rates and of u_sat. The
    /// rates are [`Self::values`]'s, to the bit, so a Jacobian pass and a plain pass agree.
    pub fn rates(&self, z: &[f64; var::N]) -> MracRates {
        use var::*;
        let (u, u_sat, rates) = self.values(z);
        let (a1, a0, bm, g) = (self.a1m(), self.a0m(), self.a0m(), self.gamma);
        let (_, d_sat, _) = self.saturate(u);
        let mut du = [0.0; N];
        du[PHI1] = z[R];
        du[PHI2] = -z[YP];
        du[R] = z[PHI1];
        du[YP] = -z[PHI2];
        let d_usat = du.map(|d| d_sat * d);
        // The adaptation's factors as in `values`: e, F[r], F[y_p], the gate and what sets it.
        let e = z[YP] - z[YM];
        let fr = a1 * z[Q1_D] + a0 * z[Q1];
        let fy = a1 * z[Q2_D] + a0 * z[Q2];
        let sum = z[R] * fr + z[YP] * fy;
        let sign = if u > 0.5 { 1.0 } else { -1.0 };
        let th = (sign * e * sum / ANTI_WINDUP_WIDTH).tanh();
        let inward = 0.5 * (1.0 + th);
        let d_inward = 0.5 * (1.0 - th * th) / ANTI_WINDUP_WIDTH;
        let (slope, d_slope) = self.inside_with_slope(u);
        let gate = slope + (1.0 - slope) * inward;
        let mut de = [0.0; N];
        de[YP] = 1.0;
        de[YM] = -1.0;
        let mut dfr = [0.0; N];
        dfr[Q1_D] = a1;
        dfr[Q1] = a0;
        let mut dfy = [0.0; N];
        dfy[Q2_D] = a1;
        dfy[Q2] = a0;
        let mut partials = [[0.0; N]; 5];
        for v in 0..N {
            let d_sum = z[R] * dfr[v]
                + z[YP] * dfy[v]
                + if v == R {
                    fr
                } else if v == YP {
                    fy
                } else {
                    0.0
                };
            let d_toward = sign * (de[v] * sum + e * d_sum);
            let d_gate = d_slope * (1.0 - inward) * du[v] + (1.0 - slope) * d_inward * d_toward;
            partials[3][v] = -g * (de[v] * fr * gate + e * dfr[v] * gate + e * fr * d_gate);
            partials[4][v] = g * (de[v] * fy * gate + e * dfy[v] * gate + e * fy * d_gate);
        }
        partials[0][R] = bm;
        partials[0][YM_D] = -a1;
        partials[0][YM] = -a0;
        partials[1][R] = 1.0;
        partials[1][Q1_D] = -a1;
        partials[1][Q1] = -a0;
        partials[2][YP] = 1.0;
        partials[2][Q2_D] = -a1;
        partials[2][Q2] = -a0;
        MracRates { u, u_sat, d_usat, rates, partials }
    }
}

/// The variables each rate of [`MracRates::rates`] depends on, in increasing order: its
/// partials in every other variable are zero whatever the state, so the Jacobian leaves them
/// out. The reference model and the two filters are linear; the adaptation rates read every
/// variable through e, the filters and the anti-windup gate, but not ẏ_m.
pub const DEPENDS_ON: [&[usize]; 5] = {
    use var::*;
    [
        &[YM, YM_D, R],
        &[Q1, Q1_D, R],
        &[Q2, Q2_D, YP],
        &[YM, Q1, Q2, Q1_D, Q2_D, PHI1, PHI2, R, YP],
        &[YM, Q1, Q2, Q1_D, Q2_D, PHI1, PHI2, R, YP],
    ]
};

/// Width of the smooth switch between frozen and kept adaptation in saturation, in units of
/// e·(r·F[r] + y_p·F[y_p]) (-).
const ANTI_WINDUP_WIDTH: f64 = 1e-4;

#[cfg(test)]
mod tests {
    use super::*;
    use crate::engine::units::kmh_to_mps;

    #[test]
    fn desired_output_stand_in() {
        let d = DesiredOutput::default();
        assert!((d.at(kmh_to_mps(20.0)).0 - 0.75).abs() < 1e-3);
        assert!((d.at(kmh_to_mps(65.0)).0 - 0.65).abs() < 1e-3);
        assert!((d.at(kmh_to_mps(120.0)).0 - 0.55).abs() < 1e-3);
        assert!(d.at(10.0).0 <= 0.75 && d.at(10.0).0 >= 0.55);
    }

    /// Central differences of [`MracParams::values`] (what the partials were before they were
    /// analytic) at a state z, rate i, variable v.
    fn difference(m: &MracParams, z: &[f64; var::N], i: usize, v: usize, h: f64) -> f64 {
        let (mut zp, mut zm) = (*z, *z);
        zp[v] += h;
        zm[v] -= h;
        (m.values(&zp).2[i] - m.values(&zm).2[i]) / (2.0 * h)
    }

    #[test]
    fn partials_match_finite_differences() {
        let m = MracParams::default();
        // Inside [0, 1]; saturated high inside the rounding (u = 1.005) with adaptation
        // pointing out, then back; below 0 inside the rounding (u = −0.004); and saturated
        // beyond it (u = 1.2), where the gate is the tanh switch alone; and u = 1.005 with the
        // adaptation half a switch width out, where the tanh switch has its slope.
        let states = [
            [0.46, 0.0, 1e-4, 0.0, 0.0, 0.0, 1.0, -0.01, 1.0, 0.5],
            [0.5, 0.02, 0.03, 0.1, -0.2, 0.05, 1.1, 0.2, 0.6, 0.55],
            [0.5, 0.02, 0.03, 0.1, -0.2, 0.05, 1.1, 0.2, 1.0, 0.475],
            [0.62, 0.02, 0.03, 0.1, -0.2, 0.05, 1.1, 0.2, 1.0, 0.475],
            [0.3, 0.6, 0.5, 0.0, 0.0, 0.0, 1.0, 1.2, 0.5, 0.42],
            [0.6, 0.1, 0.2, 0.0, 1e-4, -2e-4, 2.0, 0.0, 0.6, 0.59],
        ];
        let mut gates_seen = 0;
        for z in states {
            let u = z[var::PHI1] * z[var::R] - z[var::PHI2] * z[var::YP];
            let inside = m.inside(u);
            if inside > 0.0 && inside < 1.0 {
                gates_seen += 1;
            }
            let r = m.rates(&z);
            assert_eq!(r.rates.map(f64::to_bits), m.values(&z).2.map(f64::to_bits), "rates are values' to the bit");
            for v in 0..var::N {
                for (i, reads) in DEPENDS_ON.iter().enumerate() {
                    // Two step sizes: their agreement bounds the differences' own error.
                    let (fd, fd2) = (difference(&m, &z, i, v, 1e-7), difference(&m, &z, i, v, 3e-8));
                    let scale = fd.abs().max(1.0);
                    assert!((fd - fd2).abs() < 1e-5 * scale, "differences disagree: rate {i} var {v}: {fd} vs {fd2}");
                    assert!(
                        (fd - r.partials[i][v]).abs() < 1e-5 * scale,
                        "rate {i} var {v} at {z:?}: {fd} vs {}",
                        r.partials[i][v]
                    );
                    if !reads.contains(&v) {
                        assert_eq!(r.partials[i][v], 0.0, "rate {i} does not read var {v}");
                    }
                }
                let h = 1e-7;
                let (mut zp, mut zm) = (z, z);
                zp[v] += h;
                zm[v] -= h;
                let fd = (m.rates(&zp).u_sat - m.rates(&zm).u_sat) / (2.0 * h);
                assert!((fd - r.d_usat[v]).abs() < 1e-6 * fd.abs().max(1.0));
            }
        }
        assert!(gates_seen >= 3, "the states must cover the gate's rounding band");
    }

    #[test]
    fn saturated_adaptation_only_brings_u_back() {
        let m = MracParams::default();
        // u = 2·0.6 − 0·0.5 = 1.2: saturated high. y_p above y_m (e > 0): adaptation lowers φ₁.
        let mut z = [0.3, 0.6, 0.5, 0.0, 0.0, 0.0, 2.0, 0.0, 0.6, 0.5];
        let up = m.values(&z).2;
        assert!(up[3] < 0.0, "φ₁ must fall to bring u back: {}", up[3]);
        // y_p below y_m (e < 0) would raise u further: frozen.
        z[var::YP] = 0.2;
        z[var::YM] = 0.6;
        let frozen = m.values(&z).2;
        assert!(frozen[3].abs() < 1e-6 && frozen[4].abs() < 1e-6, "{frozen:?}");
    }

    #[test]
    fn reference_model_has_unit_dc_gain() {
        // Integrate the reference model alone to steady state: y_m → r.
        let m = MracParams::default();
        let mut z = [0.0; var::N];
        z[var::R] = 0.7;
        let dt = 1e-3;
        for _ in 0..10_000 {
            let r = m.rates(&z);
            z[var::YM] += dt * z[var::YM_D];
            z[var::YM_D] += dt * r.rates[0];
        }
        assert!((z[var::YM] - 0.7).abs() < 1e-6, "{}", z[var::YM]);
    }
}
