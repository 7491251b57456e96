//! Couplers between neighbouring carbodies (eq 3.7, 3.8). Negative force is buff
//! (compression), positive is draft (tension).

/// Coupler force law.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum CouplerLaw {
    /// `F = k·d + c·ḋ`, d = x_i − x_{i+1} (eq 3.8).
    Linear,
    /// Zero force while `−slack ≤ d < 0`, spring-damper outside (eq 3.7). The damper is
    /// faded in over `DAMPER_ENGAGE_M` of penetration so the force has no jump at the
    /// dead-band edges.
    Slack {
        /// Dead band, sk (m). Ch. 4.3: 0.03.
        slack_m: f64,
    },
}

/// Penetration past a dead-band edge over which the slack coupler's damper engages (m).
/// 0.1 mm: at k_cp = 1e9 N/m that is 100 kN, well below braking coupler forces, so the
/// damper acts fully in service while the force stays continuous at first contact.
pub const DAMPER_ENGAGE_M: f64 = 1e-4;

/// Coupler stiffness and damping.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CouplerParams {
    /// Coupler stiffness, k_cp (N/m). Table 4.1: 1.0e9.
    pub stiffness_n_per_m: f64,
    /// Coupler damping, c_cp (N·s/m). Table 4.1: 4.0e8.
    pub damping_ns_per_m: f64,
    /// Force law.
    pub law: CouplerLaw,
}

impl Default for CouplerParams {
    fn default() -> Self {
        Self { stiffness_n_per_m: 1.0e9, damping_ns_per_m: 4.0e8, law: CouplerLaw::Linear }
    }
}

/// Coupler force and its partial derivatives.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CouplerForce {
    /// F (N).
    pub force_n: f64,
    /// ∂F/∂d (N/m).
    pub d_disp: f64,
    /// ∂F/∂ḋ (N·s/m).
    pub d_rate: f64,
    /// Power dissipated in the damper (W), ≥ 0.
    pub damper_power_w: f64,
    /// Elastic energy stored (J).
    pub elastic_energy_j: f64,
}

impl CouplerParams {
    /// Force for relative displacement d = x_i − x_{i+1} and rate ḋ.
    pub fn force(&self, d: f64, rate: f64) -> CouplerForce {
        let (k, c) = (self.stiffness_n_per_m, self.damping_ns_per_m);
        match self.law {
            CouplerLaw::Linear => CouplerForce {
                force_n: k * d + c * rate,
                d_disp: k,
                d_rate: c,
                damper_power_w: c * rate * rate,
                elastic_energy_j: 0.5 * k * d * d,
            },
            CouplerLaw::Slack { slack_m } => {
                // e: penetration past the edge (positive in draft, negative in buff).
                let e = if d >= 0.0 {
                    d
                } else if d < -slack_m {
                    d + slack_m
                } else {
                    0.0
                };
                let de = if e == 0.0 && d < 0.0 && d >= -slack_m { 0.0 } else { 1.0 };
                let a = e.abs() / DAMPER_ENGAGE_M;
                let (w, dw) = if a >= 1.0 {
                    (1.0, 0.0)
                } else {
                    (a * a * (3.0 - 2.0 * a), 6.0 * a * (1.0 - a) / DAMPER_ENGAGE_M * e.signum())
                };
                CouplerForce {
                    force_n: k * e + c * w * rate,
                    d_disp: (k + c * rate * dw) * de,
                    d_rate: c * w,
                    damper_power_w: c * w * rate * rate,
                    elastic_energy_j: 0.5 * k * e * e,
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn slack_force_is_continuous_at_the_edges() {
        let p = CouplerParams { law: CouplerLaw::Slack { slack_m: 0.03 }, ..Default::default() };
        for &edge in &[0.0, -0.03] {
            let below = p.force(edge - 1e-12, -0.2).force_n;
            let above = p.force(edge + 1e-12, -0.2).force_n;
            assert!((below - above).abs() < 1.0, "jump at {edge}: {below} vs {above}");
        }
        assert_eq!(p.force(-0.01, 0.3).force_n, 0.0);
        assert!(p.force(-0.031, -0.1).force_n < 0.0);
    }
}
