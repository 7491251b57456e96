//! Air brake (ch. 2.3.3, 4.2.4): a friction torque on every wheelset, scheduled on speed.

use crate::engine::smooth::{smax, smin, CORNER};
use crate::engine::units::{mps_to_kmh, KMH_PER_MPS};

/// Air-brake schedule: zero above `on_below_kmh`, rising linearly to `torque_nm` at
/// `full_at_kmh`, constant to the stop.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AirBrake {
    /// Speed below which the brake starts to apply (km/h). Ch. 4.2.4: 15 (ch. 4.3: 22).
    pub on_below_kmh: f64,
    /// Speed at and below which it gives its full torque (km/h). Ch. 4.2.4: 5 (ch. 4.3: 12).
    pub full_at_kmh: f64,
    /// Full torque per wheelset (N·m). Ch. 4.2.4: 5,000.
    pub torque_nm: f64,
    /// Rounding of the schedule's corners, ε of [`crate::engine::smooth`] (-). Default 0.02.
    pub corner_rounding: f64,
}

impl Default for AirBrake {
    fn default() -> Self {
        Self { on_below_kmh: 15.0, full_at_kmh: 5.0, torque_nm: 5000.0, corner_rounding: CORNER }
    }
}

impl AirBrake {
    /// Scheduled torque magnitude at a forward speed (N·m) and its derivative in speed
    /// (N·m·s/m); the two corners are rounded ([`crate::engine::smooth`]).
    pub fn schedule(&self, speed_mps: f64) -> (f64, f64) {
        let span = self.on_below_kmh - self.full_at_kmh;
        let x = (self.on_below_kmh - mps_to_kmh(speed_mps)) / span;
        let (a, da, _) = smin(x, 1.0, self.corner_rounding);
        let (b, db, _) = smax(a, 0.0, self.corner_rounding);
        (self.torque_nm * b, -self.torque_nm * db * da * KMH_PER_MPS / span)
    }
}
