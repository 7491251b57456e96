//! Smooth corners for the piecewise stand-in curves (physics.md §5).
//!
//! The DC current limit, the AC torque/power limit and the air-brake schedule are piecewise
//! linear. Every corner is a jump in the derivative of the right-hand side that each axle
//! crosses at its own moment, and the error control pays for each crossing with a burst of
//! small steps. The corners are rounded with the hyperbolic smooth minimum
//! `smin(a, b) = (a + b − √((a − b)² + ε²))/2`, which differs from `min(a, b)` by at most ε/2
//! (at the corner) and by ε²/(4|a − b|) away from it.

/// Default corner rounding ε of the dimensionless stand-in curves: 0.02, so no point moves
/// by more than 1 % of the curve's full value. Zero gives the exact piecewise curves.
pub const CORNER: f64 = 0.02;

/// Smooth minimum of a and b with rounding ε, and its partials (∂/∂a, ∂/∂b).
#[inline]
pub fn smin(a: f64, b: f64, eps: f64) -> (f64, f64, f64) {
    if eps == 0.0 {
        return if a <= b { (a, 1.0, 0.0) } else { (b, 0.0, 1.0) };
    }
    let d = a - b;
    let r = (d * d + eps * eps).sqrt();
    (0.5 * (a + b - r), 0.5 * (1.0 - d / r), 0.5 * (1.0 + d / r))
}

/// Smooth maximum of a and b with rounding ε, and its partials (∂/∂a, ∂/∂b).
#[inline]
pub fn smax(a: f64, b: f64, eps: f64) -> (f64, f64, f64) {
    if eps == 0.0 {
        return if a >= b { (a, 1.0, 0.0) } else { (b, 0.0, 1.0) };
    }
    let d = a - b;
    let r = (d * d + eps * eps).sqrt();
    (0.5 * (a + b + r), 0.5 * (1.0 + d / r), 0.5 * (1.0 - d / r))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn close_to_min_and_max() {
        for &(a, b) in &[(0.3, 1.0), (1.0, 1.0), (2.0, 1.0), (-5.0, 0.0)] {
            let (m, _, _) = smin(a, b, CORNER);
            let (x, _, _) = smax(a, b, CORNER);
            assert!(m <= a.min(b) && a.min(b) - m <= CORNER / 2.0 + 1e-15);
            assert!(x >= a.max(b) && x - a.max(b) <= CORNER / 2.0 + 1e-15);
        }
        let h = 1e-7;
        let (_, da, db) = smin(0.99, 1.0, CORNER);
        assert!((da - (smin(0.99 + h, 1.0, CORNER).0 - smin(0.99 - h, 1.0, CORNER).0) / (2.0 * h)).abs() < 1e-6);
        assert!((db - (smin(0.99, 1.0 + h, CORNER).0 - smin(0.99, 1.0 - h, CORNER).0) / (2.0 * h)).abs() < 1e-6);
    }
}
