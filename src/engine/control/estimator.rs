//! Online estimate of the torque/creep slope S_T = dτ/dξ (eq 5.3) from what a locomotive can
//! measure, and the plant output the controller reads through the calibration curve,
//! `y_p = curve(N/S_T)` (ch. 5.3.2).
//!
//! Inputs, per controlled axle: the creep torque `c = τ + I·ω̇` (a disturbance observer on the
//! spin equation, from the torque the drive applies and the measured wheel speed; the engine
//! takes it as exact, its bandwidth being far above this filter's), the creepage ξ (wheel
//! speed against ground speed) and the normal load N. Using c instead of τ takes the wheel's
//! spin dynamics out: they lag the torque by milliseconds, and with τ every abrupt end of a
//! torque change (the command reaching its limit) read as a false slope.
//!
//! c, ξ and N pass the same second-order filter `1/(T s + 1)²`, whose states give the filtered
//! rates without differentiating a signal. The slope is fitted in the normalized form
//! `σ = d(c/(N·r₀))/dξ ≈ S_T/(N·r₀)` (-), so a change of load at constant torque (weight
//! transfer, pitch) moves the regressor with the creepage instead of looking like a slip, by
//! least squares with forgetting at rate β:
//!
//! `dR/dt = β·(ξ̇_f² − R)`, `dσ/dt = β·w(√R)·ξ̇_f·(ṗ_f − σ·ξ̇_f)/(R + ε²)`,
//!
//! with the excitation gate w = 0 while the RMS creepage rate √R is below ε and 1 above 2ε.
//! While the creepage moves, σ follows the slope; while it does not, σ holds (a steady stop
//! teaches nothing about the slope, and the slow drifts of load and speed there would teach it
//! something false). The regressor is the creepage, not the torque: when the wheel slips at
//! held torque ξ̇ is large, ċ ≈ 0 and σ falls to zero within milliseconds, which reads as
//! y_p → 1. σ starts at the linear creep region's slope, the calibration table's first row.
//!
//! The loop is sensitive to the filter: at T = 10 ms the controller and the estimate fell into
//! a limit cycle; 4 ms is stable on the chapter-5 cases.

/// Parameters of the slope estimator.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SlopeEstimator {
    /// Time constant T of each stage of the measurement filter (s). Default 0.004.
    pub filter_time_s: f64,
    /// Forgetting rate β of the fit (1/s). Default 500: the estimate follows a slide within
    /// a few milliseconds.
    pub rate_per_s: f64,
    /// RMS creepage rate ε below which the fit holds (1/s); it is fully on from 2ε. Default 5e-5:
    /// the application ramp moves the creepage by about 2e-4/s, a steady stop and the static
    /// start's settling by less than 1e-5/s.
    pub excitation_per_s: f64,
}

impl Default for SlopeEstimator {
    fn default() -> Self {
        Self { filter_time_s: 0.004, rate_per_s: 500.0, excitation_per_s: 5e-5 }
    }
}

/// How a controller measures its plant output y_p.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Measurement {
    /// The dissertation's reading, N/S_T through the calibration curve, with S_T the axle's
    /// own torque/creep slope at its operating point: what the online estimate converges to
    /// while the creepage moves. It carries the curve's error (the calibration ramp's dτ/dξ
    /// includes the load that weight transfer adds with the torque, and N/S_T carries N^(1/3):
    /// the curve reads y_p 0.01–0.09 high on a locomotive's axles, docs/study.md) without the estimator's
    /// transients. The default: on the chapter-5 cases it stops within −0.4 to +0.5 % of the
    /// online estimate (+1.4 to +1.9 % on a sixfold fall of μ) at the ideal measurement's cost
    /// (docs/study.md).
    Calibrated,
    /// As the dissertation does: N/S_T through the calibration curve, S_T estimated online.
    Estimated(SlopeEstimator),
    /// The true F_cr/(μN) of the axle, which no locomotive can measure (it needs μ): the
    /// yardstick for what the measurement costs.
    Ideal,
}

/// How a controller read y_p, as a prediction reports it.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize, utoipa::ToSchema)]
#[serde(rename_all = "snake_case")]
pub enum MeasurementKind {
    /// Through the calibration curve at the axle's own slope.
    Calibrated,
    /// Through the curve with S_T estimated online.
    Estimated,
    /// The true F_cr/(μN).
    Ideal,
}

impl Measurement {
    /// The kind of reading, without the estimator's settings.
    pub fn kind(&self) -> MeasurementKind {
        match self {
            Measurement::Calibrated => MeasurementKind::Calibrated,
            Measurement::Estimated(_) => MeasurementKind::Estimated,
            Measurement::Ideal => MeasurementKind::Ideal,
        }
    }

    /// What a model without estimator states reads instead: the curve (at the static axle
    /// loads in the reduced model) or the true value.
    pub fn without_estimator(&self) -> MeasurementKind {
        if self.uses_curve() {
            MeasurementKind::Calibrated
        } else {
            MeasurementKind::Ideal
        }
    }

    /// Whether y_p is read through the calibration curve.
    pub fn uses_curve(&self) -> bool {
        !matches!(self, Measurement::Ideal)
    }
}

/// Index of each estimator variable: the states, then the measured inputs.
pub mod var {
    /// First filter stage of the creep torque c.
    pub const C1: usize = 0;
    /// Second stage of c.
    pub const C2: usize = 1;
    /// First stage of ξ.
    pub const X1: usize = 2;
    /// Second stage of ξ.
    pub const X2: usize = 3;
    /// First stage of N.
    pub const N1: usize = 4;
    /// Second stage of N.
    pub const N2: usize = 5;
    /// Mean square of the filtered creepage rate R (1/s²): the fit's information.
    pub const R: usize = 6;
    /// Slope estimate σ.
    pub const SIGMA: usize = 7;
    /// Number of states.
    pub const STATES: usize = 8;
    /// Creep torque c = τ + I·ω̇ (N·m).
    pub const CREEP: usize = 8;
    /// Creepage ξ (-).
    pub const XI: usize = 9;
    /// Normal load N (N).
    pub const LOAD: usize = 10;
    /// Number of variables.
    pub const N: usize = 11;
}

impl SlopeEstimator {
    /// Rates of the states for a wheel of radius `r0` (m).
    pub fn values(&self, z: &[f64; var::N], r0: f64) -> [f64; var::STATES] {
        use var::*;
        let t = self.filter_time_s;
        // Filtered p = c/(N·r₀) and its rate, from the filtered creep torque and load.
        let (c, dc) = (z[C2], (z[C1] - z[C2]) / t);
        let (n, dn) = (z[N2], (z[N1] - z[N2]) / t);
        let dxi = (z[X1] - z[X2]) / t;
        let dp = (dc - c * dn / n) / (n * r0);
        // Least squares with forgetting at β: R follows ξ̇_f², σ the ratio weighted by it. The
        // excitation gate is 0 while the RMS creepage rate √R is below ε, 1 above 2ε (C¹).
        let (beta, eps) = (self.rate_per_s, self.excitation_per_s);
        let rms = z[R].max(0.0).sqrt();
        let q = ((rms - eps) / eps).clamp(0.0, 1.0);
        let w = q * q * (3.0 - 2.0 * q);
        let ds = beta * w * dxi * (dp - z[SIGMA] * dxi) / (z[R].max(0.0) + eps * eps);
        [
            (z[CREEP] - z[C1]) / t,
            (z[C1] - z[C2]) / t,
            (z[XI] - z[X1]) / t,
            (z[X1] - z[X2]) / t,
            (z[LOAD] - z[N1]) / t,
            (z[N1] - z[N2]) / t,
            beta * (dxi * dxi - z[R]),
            ds,
        ]
    }

    /// Rates and their partials in every variable (central differences of [`Self::values`]).
    pub fn rates(&self, z: &[f64; var::N], r0: f64) -> ([f64; var::STATES], [[f64; var::N]; var::STATES]) {
        let rates = self.values(z, r0);
        let mut d = [[0.0; var::N]; var::STATES];
        for v in 0..var::N {
            let h = 1e-7
                * z[v].abs().max(match v {
                    var::X1 | var::X2 | var::XI => 1e-4,
                    var::R => 1e-8,
                    _ => 1.0,
                });
            let (mut zp, mut zm) = (*z, *z);
            zp[v] += h;
            zm[v] -= h;
            let (rp, rm) = (self.values(&zp, r0), self.values(&zm, r0));
            for i in 0..var::STATES {
                d[i][v] = (rp[i] - rm[i]) / (2.0 * h);
            }
        }
        (rates, d)
    }

    /// N/S_T from the slope estimate (1/m) and its derivative in σ, for a wheel radius r₀.
    /// A slope at or below zero (the contact saturated or past its peak) reads as a ratio of
    /// about 1e3 1/m, far beyond the table: y_p = 1.
    pub fn ratio(sigma: f64, r0_m: f64) -> (f64, f64) {
        const FLOOR: f64 = 1e-3;
        // Smooth floor on σ, so the Jacobian stays continuous through a slide.
        let (s, ds, _) = crate::engine::smooth::smax(sigma, FLOOR / r0_m, FLOOR / r0_m);
        (1.0 / (r0_m * s), -ds / (r0_m * s * s))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const R0: f64 = 0.5;
    const AXLE_LOAD_N: f64 = 3.2e5;

    /// Integrates the estimator alone (explicit Euler, 10 µs) on signals c(t), ξ(t).
    fn run(est: &SlopeEstimator, sigma0: f64, t_end: f64, signal: impl Fn(f64) -> (f64, f64)) -> f64 {
        use var::*;
        let dt = 1e-5;
        let (c0, x0) = signal(0.0);
        let mut s = [c0, c0, x0, x0, AXLE_LOAD_N, AXLE_LOAD_N, 0.0, sigma0];
        let mut t = 0.0;
        while t < t_end {
            let (c, xi) = signal(t);
            let mut z = [0.0; N];
            z[..STATES].copy_from_slice(&s);
            z[CREEP] = c;
            z[XI] = xi;
            z[LOAD] = AXLE_LOAD_N;
            let r = est.values(&z, R0);
            for i in 0..STATES {
                s[i] += dt * r[i];
            }
            t += dt;
        }
        s[SIGMA]
    }

    #[test]
    fn finds_the_slope_of_a_quasi_static_ramp() {
        // Creep torque = 40·N·r₀·ξ while ξ ramps at 1e-3/s: the estimate converges to 40 from
        // the linear region's 110.
        let est = SlopeEstimator::default();
        let s = run(&est, 110.0, 0.3, |t| (40.0 * AXLE_LOAD_N * R0 * 1e-3 * t, 1e-3 * t));
        assert!((s - 40.0).abs() < 1e-3 * 40.0, "{s}");
    }

    #[test]
    fn holds_without_excitation_and_falls_in_a_slide() {
        let est = SlopeEstimator::default();
        // Nothing moves: the estimate holds.
        assert_eq!(run(&est, 55.0, 0.5, |_| (3e4, 0.002)), 55.0);
        // Creepage runs away at held creep torque: the slope falls to (nearly) zero in 40 ms.
        let s = run(&est, 55.0, 0.04, |t| (3e4, 0.002 + 5.0 * t));
        assert!(s < 0.5, "{s}");
    }

    #[test]
    fn partials_are_finite_and_damp_the_estimate() {
        let est = SlopeEstimator::default();
        let mut z = [0.0; var::N];
        z.copy_from_slice(&[3.0e4, 2.99e4, 2.1e-3, 2.05e-3, 3.2e5, 3.19e5, 1e-6, 48.0, 3.01e4, 2.2e-3, 3.2e5]);
        let (r, d) = est.rates(&z, R0);
        assert!(r.iter().all(|v| v.is_finite()) && d.iter().flatten().all(|v| v.is_finite()));
        assert!(d[var::SIGMA][var::SIGMA] < 0.0);
        assert!((d[0][var::CREEP] - 1.0 / est.filter_time_s).abs() < 1e-3);
    }

    #[test]
    fn ratio_floors_the_slope_smoothly() {
        let (x, dx) = SlopeEstimator::ratio(50.0, 0.5);
        assert!((x - 0.04).abs() < 1e-6 && dx < 0.0);
        assert!(SlopeEstimator::ratio(-10.0, 0.5).0 > 100.0);
    }
}
