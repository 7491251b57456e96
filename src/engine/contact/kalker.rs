//! Kalker's empirical creep force reduced to the longitudinal direction (eq 2.10–2.12,
//! Table 2.3), with the lock-up criterion of eq 2.13.

use super::Ellipse;
use crate::engine::table::linear_value as interp;

/// Table 2.3: Kalker's normalized longitudinal coefficient φ against the ellipse ratio, for
/// σ = ν = 1/4 and 1/2. Ratio g = a/b ≤ 1 in the upper half, b/a ≤ 1 in the lower half; the
/// row is indexed here by b/a over (0, 5] so one table covers both.
const PHI_QUARTER: [(f64, f64); 9] = [
    (0.2, 0.3633),
    (0.4, 0.4933),
    (0.6, 0.5645),
    (0.8, 0.6086),
    (1.0, 0.638_136), // (4 − 3σ)π/16 at σ = 1/4
    (1.25, 0.6633),   // a/b = 0.8
    (1.666_666_666_666_666_7, 0.6893),
    (2.5, 0.7151),
    (5.0, 0.7377),
];
const PHI_HALF: [(f64, f64); 9] = [
    (0.2, 0.3171),
    (0.4, 0.4112),
    (0.6, 0.4549),
    (0.8, 0.4779),
    (1.0, 0.490_874), // (4 − 3σ)π/16 at σ = 1/2
    (1.25, 0.5000),
    (1.666_666_666_666_666_7, 0.5066),
    (2.5, 0.5096),
    (5.0, 0.5068),
];

/// Kalker's φ for an ellipse with semi-axes (a, b) and Poisson's ratio ν, interpolated in b/a
/// and linearly in ν between the σ = 1/4 and σ = 1/2 columns.
pub fn kalker_phi(a: f64, b: f64, nu: f64) -> f64 {
    let ratio = b / a;
    let q = interp(&PHI_QUARTER, ratio);
    let h = interp(&PHI_HALF, ratio);
    q + (h - q) * (nu - 0.25) / 0.25
}

/// Normalized creep force f(τ) of eq 2.12 (`|F_cr|/(μN)`), with its derivative df/dτ.
/// f is C¹ at τ = 1 (f' → 0 from below), so saturation needs no special case in a Jacobian.
pub fn normalized_creep(tau: f64) -> (f64, f64) {
    let (f, df, _) = normalized_creep_with_root(tau);
    (f, df)
}

/// [`normalized_creep`] with √(1 − τ²) (0 from τ = 1 on), which f''(τ) reads too.
fn normalized_creep_with_root(tau: f64) -> (f64, f64, f64) {
    if tau >= 1.0 {
        return (1.0, 0.0, 0.0);
    }
    let s = (1.0 - tau * tau).sqrt();
    let ac = tau.acos();
    let f = 1.5 * tau * ac + 1.0 - (1.0 + 0.5 * tau * tau) * s;
    let df = 1.5 * ac - 1.5 * tau * s;
    (f, df, s)
}

/// Creep force on one wheel and what it takes to differentiate it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CreepForce {
    /// Longitudinal creep force on the wheel, F_cr (N); negative (backward) while braking.
    pub force_n: f64,
    /// Normalized creep force F_cr/(μN) as a magnitude (-).
    pub normalized: f64,
    /// ∂F_cr/∂ξ (N per unit creepage).
    pub d_force_d_creepage: f64,
    /// ∂F_cr/∂N at fixed creepage (-).
    pub d_force_d_load: f64,
    /// ∂F_cr/∂μ at fixed creepage and load (N).
    pub d_force_d_mu: f64,
    /// ∂(F_cr/μN)/∂ξ of the normalized magnitude (-).
    pub d_norm_d_creepage: f64,
    /// ∂(F_cr/μN)/∂N (1/N).
    pub d_norm_d_load: f64,
    /// ∂(F_cr/μN)/∂μ (-).
    pub d_norm_d_mu: f64,
    /// The torque/creep slope at the same point (what S_T measures at fixed μ and load).
    pub slope: CreepSlope,
}

/// Kalker's empirical creep force on one wheel at creepage ξ (positive while braking), wheel
/// normal load N (N) and adhesion μ: `F_cr = −sign(ξ)·μ·N·f(τ)`, `τ = π a b G |ξ| / (3 μ N φ)`.
pub fn creep_force(ellipse: &Ellipse, creepage: f64, wheel_load_n: f64, mu: f64) -> CreepForce {
    creep_force_with(ellipse, creepage, wheel_load_n, mu, true)
}

/// [`creep_force`] with its partials only when `partials` is set; without, they are zero and
/// only the force, the normalized force and the slope's value are formed (to the bit as
/// [`creep_force`] forms them): a pass without a Jacobian reads nothing else.
pub fn creep_force_with(ellipse: &Ellipse, creepage: f64, wheel_load_n: f64, mu: f64, partials: bool) -> CreepForce {
    let n = wheel_load_n.max(1.0);
    let k = ellipse.creep_stiffness_n(n);
    let tau = k * creepage.abs() / (mu * n);
    let (f, df, root) = normalized_creep_with_root(tau);
    let sign = if creepage >= 0.0 { 1.0 } else { -1.0 };
    let force = -sign * mu * n * f;
    if !partials {
        return CreepForce {
            force_n: force,
            normalized: f,
            d_force_d_creepage: 0.0,
            d_force_d_load: 0.0,
            d_force_d_mu: 0.0,
            d_norm_d_creepage: 0.0,
            d_norm_d_load: 0.0,
            d_norm_d_mu: 0.0,
            slope: CreepSlope { slope_n: k * df, d_creepage: 0.0, d_load: 0.0, d_mu: 0.0 },
        };
    }
    // ∂F/∂ξ = −μN f'(τ) · k/(μN) · sign·sign = −k f'(τ) (for either sign of ξ).
    let d_xi = -k * df;
    // ∂τ/∂N = τ·(2/3 − 1)/N; ∂(μ N f)/∂N = μ f + μ N f' ∂τ/∂N.
    // Below 1 N the load is clamped (a wheel about to lift): no dependence left.
    let d_n = if wheel_load_n < 1.0 { 0.0 } else { -sign * mu * (f + df * tau * (-1.0 / 3.0)) };
    // ∂(μ f)/∂μ = f + μ f' ∂τ/∂μ = f − f'τ.
    let d_mu = -sign * n * (f - df * tau);
    CreepForce {
        slope: slope_at(k, tau, df, root, n, mu, sign, wheel_load_n < 1.0),
        force_n: force,
        normalized: f,
        d_force_d_creepage: d_xi,
        d_force_d_load: d_n,
        d_force_d_mu: d_mu,
        d_norm_d_creepage: df * sign * k / (mu * n),
        d_norm_d_load: if wheel_load_n < 1.0 { 0.0 } else { -df * tau / (3.0 * n) },
        d_norm_d_mu: -df * tau / mu,
    }
}

/// The torque/creep slope of one wheel's contact: `g = |∂F_cr/∂ξ| = k·f'(τ)` (N per unit
/// creepage), what S_T = dτ/dξ (eq 5.3) measures at a fixed μ and load, with its partials
/// in ξ, the wheel load N and μ. f''(τ) = −3√(1 − τ²) is continuous and zero at τ = 1, so
/// the slope falls smoothly to zero at saturation.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CreepSlope {
    /// g (N per unit creepage).
    pub slope_n: f64,
    /// ∂g/∂ξ (N).
    pub d_creepage: f64,
    /// ∂g/∂N (per unit creepage).
    pub d_load: f64,
    /// ∂g/∂μ (N per unit creepage).
    pub d_mu: f64,
}

/// [`CreepSlope`] at creepage ξ, wheel normal load N (N) and adhesion μ: the slope that
/// [`creep_force`]'s answer carries.
pub fn creep_slope(ellipse: &Ellipse, creepage: f64, wheel_load_n: f64, mu: f64) -> CreepSlope {
    creep_force(ellipse, creepage, wheel_load_n, mu).slope
}

/// The slope from the contact stiffness k, τ, f'(τ), √(1 − τ²), the (clamped) load, μ, the
/// creepage's sign and whether the load was clamped.
#[allow(clippy::too_many_arguments)]
fn slope_at(k: f64, tau: f64, df: f64, root: f64, n: f64, mu: f64, sign: f64, clamped: bool) -> CreepSlope {
    let ddf = if tau >= 1.0 { 0.0 } else { -3.0 * root };
    // τ ∝ |ξ|·N^(−1/3)/μ and k ∝ N^(2/3).
    let d_n = if clamped { 0.0 } else { (2.0 / 3.0) * k / n * df - k * ddf * tau / (3.0 * n) };
    CreepSlope { slope_n: k * df, d_creepage: k * ddf * sign * k / (mu * n), d_load: d_n, d_mu: -k * ddf * tau / mu }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::engine::contact::ContactGeometry;

    #[test]
    fn normalized_creep_shape() {
        assert_eq!(normalized_creep(0.0).0, 0.0);
        assert!((normalized_creep(1.0).0 - 1.0).abs() < 1e-15);
        // Monotone, slope 3π/4 at the origin.
        assert!((normalized_creep(0.0).1 - 3.0 * std::f64::consts::PI / 4.0).abs() < 1e-12);
        let mut last = 0.0;
        for i in 1..=100 {
            let (f, _) = normalized_creep(i as f64 / 100.0);
            assert!(f > last);
            last = f;
        }
    }

    #[test]
    fn derivatives_match_finite_differences() {
        let e = ContactGeometry::default().ellipse();
        for &(xi, n, mu) in &[(0.001, 150e3, 0.3), (0.004, 120e3, 0.2), (-0.002, 160e3, 0.4), (0.02, 150e3, 0.1)] {
            let c = creep_force(&e, xi, n, mu);
            let h = 1e-8;
            let fd = (creep_force(&e, xi + h, n, mu).force_n - creep_force(&e, xi - h, n, mu).force_n) / (2.0 * h);
            assert!((fd - c.d_force_d_creepage).abs() <= 1e-5 * fd.abs().max(1.0), "{fd} vs {}", c.d_force_d_creepage);
            let hn = 1.0;
            let fdn = (creep_force(&e, xi, n + hn, mu).force_n - creep_force(&e, xi, n - hn, mu).force_n) / (2.0 * hn);
            assert!((fdn - c.d_force_d_load).abs() <= 1e-5 * fdn.abs().max(1e-3), "{fdn} vs {}", c.d_force_d_load);
            let hm = 1e-7;
            let fdm = (creep_force(&e, xi, n, mu + hm).force_n - creep_force(&e, xi, n, mu - hm).force_n) / (2.0 * hm);
            assert!((fdm - c.d_force_d_mu).abs() <= 1e-4 * fdm.abs().max(1.0), "{fdm} vs {}", c.d_force_d_mu);
            let nf = |xi: f64, n: f64, mu: f64| creep_force(&e, xi, n, mu).normalized;
            let fd = (nf(xi + h, n, mu) - nf(xi - h, n, mu)) / (2.0 * h);
            assert!((fd - c.d_norm_d_creepage).abs() <= 1e-5 * fd.abs().max(1e-3), "{fd} vs {}", c.d_norm_d_creepage);
            let fd = (nf(xi, n + hn, mu) - nf(xi, n - hn, mu)) / (2.0 * hn);
            assert!((fd - c.d_norm_d_load).abs() <= 1e-5 * fd.abs().max(1e-9), "{fd} vs {}", c.d_norm_d_load);
            let fd = (nf(xi, n, mu + hm) - nf(xi, n, mu - hm)) / (2.0 * hm);
            assert!((fd - c.d_norm_d_mu).abs() <= 1e-4 * fd.abs().max(1e-3), "{fd} vs {}", c.d_norm_d_mu);
        }
    }

    #[test]
    fn precomputed_stiffness_is_the_table_formula() {
        let e = ContactGeometry::default().ellipse();
        let n = 150e3;
        let (a, b) = e.semi_axes_m(n);
        let k = std::f64::consts::PI * a * b * e.shear_modulus_pa / (3.0 * kalker_phi(a, b, e.poisson_ratio));
        let xi = 1e-6;
        let f = creep_force(&e, xi, n, 0.3);
        // Linear regime: |F| ≈ μN·(3π/4)·τ = (3π/4)·k·ξ, off by 0.64·τ ≈ 1e-4 at this creepage.
        assert!((f.force_n.abs() / (0.75 * std::f64::consts::PI * k * xi) - 1.0).abs() < 1e-3);
    }

    #[test]
    fn values_without_partials_are_the_same_bits() {
        let e = ContactGeometry::default().ellipse();
        for &(xi, n, mu) in &[(0.001, 150e3, 0.3), (-0.002, 160e3, 0.4), (0.5, 150e3, 0.25), (0.01, 0.5, 0.2)] {
            let (full, plain) = (creep_force(&e, xi, n, mu), creep_force_with(&e, xi, n, mu, false));
            assert_eq!(full.force_n.to_bits(), plain.force_n.to_bits());
            assert_eq!(full.normalized.to_bits(), plain.normalized.to_bits());
            assert_eq!(full.slope.slope_n.to_bits(), plain.slope.slope_n.to_bits());
            assert_eq!((plain.d_force_d_creepage, plain.d_norm_d_load, plain.slope.d_mu), (0.0, 0.0, 0.0));
        }
    }

    #[test]
    fn saturates_at_mu_n() {
        let e = ContactGeometry::default().ellipse();
        let c = creep_force(&e, 0.5, 150e3, 0.25);
        assert!((c.force_n + 0.25 * 150e3).abs() < 1e-6);
        assert_eq!(c.normalized, 1.0);
    }

    #[test]
    fn creep_slope_is_the_force_slope_with_its_partials() {
        let e = ContactGeometry::default().ellipse();
        for &(xi, n, mu) in &[(0.001, 150e3, 0.3), (0.004, 120e3, 0.2), (-0.002, 160e3, 0.4), (0.006, 150e3, 0.1)] {
            let g = creep_slope(&e, xi, n, mu);
            assert!((g.slope_n + creep_force(&e, xi, n, mu).d_force_d_creepage).abs() <= 1e-9 * g.slope_n);
            // Central differences; tolerance 1e-5 relative (the steps keep truncation and
            // rounding both near 1e-8).
            let fd = |a: CreepSlope, b: CreepSlope, h: f64| (a.slope_n - b.slope_n) / (2.0 * h);
            let (hx, hn, hm) = (1e-8, 1.0, 1e-7);
            let dx = fd(creep_slope(&e, xi + hx, n, mu), creep_slope(&e, xi - hx, n, mu), hx);
            let dn = fd(creep_slope(&e, xi, n + hn, mu), creep_slope(&e, xi, n - hn, mu), hn);
            let dm = fd(creep_slope(&e, xi, n, mu + hm), creep_slope(&e, xi, n, mu - hm), hm);
            assert!((dx - g.d_creepage).abs() <= 1e-5 * dx.abs().max(1.0), "ξ: {dx} vs {}", g.d_creepage);
            assert!((dn - g.d_load).abs() <= 1e-5 * dn.abs().max(1e-3), "N: {dn} vs {}", g.d_load);
            assert!((dm - g.d_mu).abs() <= 1e-5 * dm.abs().max(1.0), "μ: {dm} vs {}", g.d_mu);
        }
        // Saturated: no slope left.
        assert_eq!(creep_slope(&e, 0.5, 150e3, 0.1).slope_n, 0.0);
    }
}
