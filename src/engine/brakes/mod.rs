//! Brakes (ch. 2.3.2–2.3.3, 4.2.3–4.2.4; physics.md §5, airbrake.md): DC and AC dynamic brakes
//! on the locomotive axles ([`dynamic`]), the seed's air brake on every axle ([`air`]), the
//! automatic air brake of airbrake.md with its application, brake-pipe propagation, cylinder
//! and shoe ([`pneumatic`]), and the dynamic brake's application envelope ([`Application`]).

pub mod air;
pub mod dynamic;
pub mod pneumatic;

pub use air::AirBrake;
pub use dynamic::{AcMotor, DcMotor, MotorKind};
pub use pneumatic::Pneumatic;

/// Dynamic-brake application in time: nothing until `delay_s`, then a linear rise to full
/// command over `ramp_s` (ch. 4.5: 1 s delay, full at 5 s).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Application {
    /// Delay from the brake request to the start of the rise (s). Default 1.0.
    pub delay_s: f64,
    /// Duration of the linear rise to full command (s). Default 4.0.
    pub ramp_s: f64,
}

impl Default for Application {
    fn default() -> Self {
        Self { delay_s: 1.0, ramp_s: 4.0 }
    }
}

impl Application {
    /// Fraction of the commanded brake applied at time t (0…1).
    pub fn factor(&self, t: f64) -> f64 {
        if t < self.delay_s {
            0.0
        } else if self.ramp_s <= 0.0 || t >= self.delay_s + self.ramp_s {
            1.0
        } else {
            (t - self.delay_s) / self.ramp_s
        }
    }

    /// Times at which the envelope kinks.
    pub fn breakpoints(&self) -> [f64; 2] {
        [self.delay_s, self.delay_s + self.ramp_s]
    }
}

/// Fixed brake positions of chapter 4: fractions of the available motor effort.
/// p₁ = 0.485, p₂ = 0.585, p₃ = 1.0 (peak axle torques 20.9, 25.1 and 43.0 kN·m).
pub const NOTCH_FRACTIONS: [f64; 3] = [0.485, 0.585, 1.0];
