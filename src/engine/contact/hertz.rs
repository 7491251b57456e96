//! Hertz contact ellipse (eq 2.2–2.7, Table 2.1).

use crate::engine::table::linear_value as interp;

/// Table 2.1: Hertz coefficients m and n against θ (degrees).
const HERTZ_M_N: [(f64, f64, f64); 23] = [
    (0.5, 61.4, 0.1018),
    (1.5, 36.89, 0.1314),
    (2.0, 27.48, 0.1522),
    (3.0, 22.26, 0.1691),
    (4.0, 16.5, 0.1964),
    (6.0, 13.31, 0.2188),
    (7.0, 9.79, 0.2552),
    (8.0, 7.86, 0.285),
    (10.0, 6.604, 0.3112),
    (20.0, 3.813, 0.4123),
    (30.0, 2.731, 0.493),
    (35.0, 2.397, 0.530),
    (40.0, 2.136, 0.567),
    (45.0, 1.926, 0.604),
    (50.0, 1.754, 0.641),
    (55.0, 1.611, 0.678),
    (60.0, 1.486, 0.717),
    (65.0, 1.378, 0.759),
    (70.0, 1.284, 0.802),
    (75.0, 1.202, 0.846),
    (80.0, 1.128, 0.893),
    (85.0, 1.061, 0.944),
    (90.0, 1.000, 1.000),
];

/// Wheel and rail geometry and material (eq 2.3; defaults from physics.md §2).
#[derive(Clone, Debug, PartialEq)]
pub struct ContactGeometry {
    /// Principal rolling radius of the wheel, R1w (m). Table 4.1: 0.5.
    pub wheel_rolling_radius_m: f64,
    /// Transverse radius of the wheel profile, R2w (m). Table 4.1: ∞ (conical).
    pub wheel_transverse_radius_m: f64,
    /// Principal radius of the rail, R1r (m). Table 4.1: ∞ (tangent track).
    pub rail_rolling_radius_m: f64,
    /// Transverse radius of the rail head, R2r (m). Table 4.1: 0.2.
    pub rail_transverse_radius_m: f64,
    /// Young's modulus of wheel and rail steel, E (Pa). Not in the dissertation: 2.1e11.
    pub youngs_modulus_pa: f64,
    /// Poisson's ratio, ν (-). Not in the dissertation: 0.3.
    pub poisson_ratio: f64,
}

impl Default for ContactGeometry {
    fn default() -> Self {
        Self {
            wheel_rolling_radius_m: 0.5,
            wheel_transverse_radius_m: f64::INFINITY,
            rail_rolling_radius_m: f64::INFINITY,
            rail_transverse_radius_m: 0.2,
            youngs_modulus_pa: 2.1e11,
            poisson_ratio: 0.3,
        }
    }
}

/// What the contact geometry fixes once: the ellipse shape and its load scaling.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Ellipse {
    /// Hertz m (Table 2.1) (-).
    pub m: f64,
    /// Hertz n (Table 2.1) (-).
    pub n: f64,
    /// `[3π(K1 + K2)/(4 K3)]^(1/3)`: semi-axes are m·c·N^(1/3), n·c·N^(1/3) (m/N^(1/3)).
    pub scale: f64,
    /// Shear modulus G = E/(2(1 + ν)) (Pa).
    pub shear_modulus_pa: f64,
    /// Poisson's ratio, for Kalker's coefficients (-).
    pub poisson_ratio: f64,
    /// Kalker's φ (Table 2.3). It depends on b/a = n/m only, so not on the load (-).
    pub phi: f64,
    /// `π·a·b·G/(3φ)` per N^(2/3): the creep stiffness of eq 2.12 is this times N^(2/3) (N^(1/3)).
    pub creep_stiffness_per_load23: f64,
}

fn inv(r: f64) -> f64 {
    if r.is_infinite() {
        0.0
    } else {
        1.0 / r
    }
}

impl ContactGeometry {
    /// Builds the ellipse constants for ψ = 0 (eq 2.3–2.5). K1 = K2 = (1 − ν²)/(πE): eq 2.6
    /// prints 1 − ν, a slip (physics.md §2).
    pub fn ellipse(&self) -> Ellipse {
        let nu = self.poisson_ratio;
        let k1 = (1.0 - nu * nu) / (std::f64::consts::PI * self.youngs_modulus_pa);
        let (w1, w2) = (inv(self.wheel_rolling_radius_m), inv(self.wheel_transverse_radius_m));
        let (r1, r2) = (inv(self.rail_rolling_radius_m), inv(self.rail_transverse_radius_m));
        let k3 = 0.5 * (w1 + w2 + r1 + r2);
        // eq 2.4 with ψ = 0.
        let k4 = 0.5 * ((w1 + w2).powi(2) + (r1 + r2).powi(2) + 2.0 * (w1 - w2) * (r1 - r2)).abs().sqrt();
        let theta_deg = (k4 / k3).clamp(-1.0, 1.0).acos().to_degrees();
        let m_table: Vec<(f64, f64)> = HERTZ_M_N.iter().map(|r| (r.0, r.1)).collect();
        let n_table: Vec<(f64, f64)> = HERTZ_M_N.iter().map(|r| (r.0, r.2)).collect();
        let scale = (3.0 * std::f64::consts::PI * 2.0 * k1 / (4.0 * k3)).cbrt();
        let (m, n) = (interp(&m_table, theta_deg), interp(&n_table, theta_deg));
        let g = self.youngs_modulus_pa / (2.0 * (1.0 + nu));
        let phi = super::kalker::kalker_phi(m, n, nu);
        Ellipse {
            m,
            n,
            scale,
            shear_modulus_pa: g,
            poisson_ratio: nu,
            phi,
            creep_stiffness_per_load23: std::f64::consts::PI * m * n * scale * scale * g / (3.0 * phi),
        }
    }
}

impl Ellipse {
    /// Semi-axes (a, b) for a wheel normal load (m); eq 2.2.
    pub fn semi_axes_m(&self, wheel_load_n: f64) -> (f64, f64) {
        let c = self.scale * wheel_load_n.max(0.0).cbrt();
        (self.m * c, self.n * c)
    }

    /// Creep stiffness k = πabG/(3φ) of a wheel under `wheel_load_n` (N, clamped at 1 N):
    /// [`Self::creep_stiffness_per_load23`] times N^(2/3), as a·b ∝ N^(2/3) and φ depends on b/a
    /// only (N).
    pub fn creep_stiffness_n(&self, wheel_load_n: f64) -> f64 {
        let c = wheel_load_n.max(1.0).cbrt();
        self.creep_stiffness_per_load23 * c * c
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn default_geometry_interpolates_theta() {
        let e = ContactGeometry::default().ellipse();
        // K4/K3 = 1.5/3.5, θ = 64.62°: between the 60° and 65° rows, not snapped to either.
        assert!(e.m < 1.486 && e.m > 1.378, "m = {}", e.m);
        assert!(e.n > 0.717 && e.n < 0.759, "n = {}", e.n);
        let (a, b) = e.semi_axes_m(160e3);
        // About 9 mm by 5 mm for 160 kN on a 0.5 m wheel and a 0.2 m rail crown.
        assert!((a - 9.2e-3).abs() < 0.5e-3 && (b - 5.0e-3).abs() < 0.5e-3, "a = {a}, b = {b}");
    }
}
