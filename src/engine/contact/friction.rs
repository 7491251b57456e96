//! The friction coefficient against slip velocity: what a sliding wheel keeps of the adhesion.
//!
//! Kalker's curve (eq 2.12) saturates at μN and stays there however fast the wheel slips, so a
//! locked wheel would brake with the full adhesion. Measured creep curves fall past their peak
//! instead, towards a kinetic level, the faster the further. Polach (2005) writes the friction
//! coefficient as a function of the slip velocity w = |V − r₀ω|,
//!
//! `μ(w) = μ₀ · ((1 − A)·e^(−B·w) + A)`,
//!
//! μ₀ the maximum at zero slip velocity, A the ratio of the friction coefficient at infinite
//! slip velocity to μ₀, B the exponential rate of the decrease (s/m). The contact applies it
//! inside Kalker's curve: in the adhesion region a rolling wheel slips at cm/s (creepage
//! 0.1–0.3 % at 20 m/s), where μ(w) is 1–2 % below μ₀ and the force is Kalker's at that μ; once
//! the wheel saturates its force is μ(w)·N and falls as it slips faster; a locked wheel (w = V)
//! brakes at μ(V)·N.
//!
//! `adhesion` keeps meaning μ₀, the peak: what a back office measures or estimates.

/// How the friction coefficient depends on the slip velocity.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum FrictionLaw {
    /// μ does not fall with slip: the dissertation's contact (eq 2.12 saturating at μN).
    Constant,
    /// μ falls with slip velocity as Polach's exponential law has it.
    Falling(FallingFriction),
}

/// Polach's falling friction, `μ(w) = μ₀·((1 − A)·e^(−B·w) + A)`.
///
/// Defaults: A = 0.40 and B = 0.60 s/m. Polach (2005, "Creep forces in simulations of traction
/// vehicles running on adhesion limit", Wear 258, 992–1000) gives for dry rail μ₀ 0.55,
/// A 0.40, B 0.60 s/m and for wet rail μ₀ 0.30, A 0.40, B 0.20 s/m (the Open Rails simulator's
/// implementation of his model reproduces both rows). A is the same in both; the dry B falls
/// faster, so it leaves a sliding wheel less friction at every slip velocity: the conservative
/// choice for a stopping distance, taken whatever the rail.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FallingFriction {
    /// A: the friction coefficient at infinite slip velocity as a share of μ₀ (-), in (0, 1].
    /// Polach 2005, dry and wet rail: 0.40.
    pub kinetic_ratio: f64,
    /// B: the exponential rate of the fall with slip velocity (s/m). Polach 2005: 0.60 dry,
    /// 0.20 wet; 0.60 by default (the faster fall).
    pub decay_s_per_m: f64,
}

impl Default for FallingFriction {
    fn default() -> Self {
        Self { kinetic_ratio: 0.40, decay_s_per_m: 0.60 }
    }
}

impl Default for FrictionLaw {
    fn default() -> Self {
        FrictionLaw::Falling(FallingFriction::default())
    }
}

impl FrictionLaw {
    /// μ(w)/μ₀ at slip velocity `slip_speed_mps` (either sign: the law reads |w|), with its
    /// derivative in the signed slip velocity (s/m).
    #[inline]
    pub fn ratio(&self, slip_speed_mps: f64) -> (f64, f64) {
        match self {
            FrictionLaw::Constant => (1.0, 0.0),
            FrictionLaw::Falling(f) => {
                let e = (-f.decay_s_per_m * slip_speed_mps.abs()).exp();
                let a = f.kinetic_ratio;
                ((1.0 - a) * e + a, -(1.0 - a) * f.decay_s_per_m * e * slip_speed_mps.signum())
            }
        }
    }

    /// Whether μ stays μ₀ whatever the slip (the law of the dissertation).
    pub fn is_constant(&self) -> bool {
        matches!(self, FrictionLaw::Constant)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn falls_from_the_peak_to_the_kinetic_level() {
        let law = FrictionLaw::default();
        assert_eq!(law.ratio(0.0).0, 1.0);
        // 1/B = 1.67 m/s: e⁻¹ of the way from A to 1.
        let (r, _) = law.ratio(1.0 / 0.6);
        assert!((r - (0.6 * (-1.0f64).exp() + 0.4)).abs() < 1e-15);
        // A locked wheel at 80 km/h keeps A of μ₀ to 1e-5.
        assert!((law.ratio(22.2).0 - 0.4).abs() < 1e-5);
        // Either sign of slip, the same friction, and it only falls.
        assert_eq!(law.ratio(-3.0).0, law.ratio(3.0).0);
        let mut last = 1.0;
        for i in 1..100 {
            let (r, d) = law.ratio(i as f64 * 0.3);
            assert!(r < last && d < 0.0);
            last = r;
        }
    }

    #[test]
    fn derivative_matches_finite_differences() {
        let law = FrictionLaw::Falling(FallingFriction { kinetic_ratio: 0.3, decay_s_per_m: 0.2 });
        for &w in &[-5.0, -0.01, 0.02, 0.7, 12.0] {
            let h = 1e-6;
            let fd = (law.ratio(w + h).0 - law.ratio(w - h).0) / (2.0 * h);
            // Central difference of an exponential: truncation ~h², rounding ~1e-16/h.
            assert!((fd - law.ratio(w).1).abs() < 1e-8, "{w}: {fd} vs {}", law.ratio(w).1);
        }
    }

    #[test]
    fn the_constant_law_is_the_dissertations() {
        assert_eq!(FrictionLaw::Constant.ratio(20.0), (1.0, 0.0));
    }
}
