//! Square-wave parameter disturbances for the robustness study of chapter 6: a factor
//! `1 ± a` on one group of plant parameters, switching sign at given times.

/// What a disturbance scales.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Target {
    /// Coupler stiffness and damping together (ch. 6: ±25 %).
    CouplerStiffnessAndDamping,
    /// Primary suspension stiffness and damping, x and z (ch. 6: ±25 %).
    PrimarySuspension,
    /// The creepage the contact sees, ξ (ch. 6: ±20 %).
    LongitudinalCreepage,
    /// The normal load the contact sees, N (ch. 6: ±20 %).
    NormalLoad,
    /// The dynamic-brake torque the motors deliver (ch. 6: ±20 %).
    BrakingTorque,
}

/// One square-wave disturbance: `1 + a` until the first switch, then alternating sign at each
/// switch time, keeping the last sign after the last one.
#[derive(Clone, Debug, PartialEq)]
pub struct Disturbance {
    /// What it scales.
    pub target: Target,
    /// Relative amplitude a (-), e.g. 0.25.
    pub amplitude: f64,
    /// Times at which the sign flips (s), increasing. Ch. 6: 15, 30, 45, 60.
    pub switch_times_s: Vec<f64>,
}

impl Disturbance {
    /// The factor at time t.
    pub fn factor(&self, t: f64) -> f64 {
        let flips = self.switch_times_s.partition_point(|&s| s <= t);
        if flips % 2 == 0 {
            1.0 + self.amplitude
        } else {
            1.0 - self.amplitude
        }
    }
}

/// The product of every disturbance on `target` at time t (1 when none).
pub fn factor(ds: &[Disturbance], target: Target, t: f64) -> f64 {
    ds.iter().filter(|d| d.target == target).map(|d| d.factor(t)).product()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn square_wave() {
        let d =
            Disturbance { target: Target::NormalLoad, amplitude: 0.2, switch_times_s: vec![15.0, 30.0, 45.0, 60.0] };
        assert_eq!(d.factor(0.0), 1.2);
        assert_eq!(d.factor(15.0), 0.8);
        assert_eq!(d.factor(44.9), 1.2);
        assert_eq!(d.factor(100.0), 1.2);
        assert_eq!(factor(&[d], Target::BrakingTorque, 3.0), 1.0);
    }
}
