//! How the integrators choose their steps: every step-control number of [`super::explicit`] and
//! [`super::rosenbrock`] in one place.
//!
//! Where the two differ, each keeps the value its predictions were recorded with
//! (`tests/data/solver-bits.json` and the seed and snapshot cases pin them to the bit): a value
//! changed here changes predictions. Where a method's reference code explains a value, that is
//! said; where no reason was recorded for a difference, that is said too, and it is kept
//! because unifying it would move answers for no measured gain.

/// The step factors of one integrator after an error estimate `en` (the weighted max norm of
/// [`super::error_norm`]; a step is accepted at `en ≤ 1`): `safety · en^exponent`, clamped.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct StepControl {
    /// −1/(q + 1), q the order of the estimate's lower member: the factor that would bring the
    /// estimate to 1 if it scaled as h^(q+1).
    pub exponent: f64,
    /// The share of that factor taken (-).
    pub safety: f64,
    /// Largest growth after an accepted step, also the growth after an estimate of zero (-).
    pub grow_max: f64,
    /// Smallest factor after an accepted step (-).
    pub grow_min: f64,
    /// Largest factor after a rejection: a rejected step shrinks at least this much (-).
    pub shrink_max: f64,
    /// The factor after a rejection with no usable estimate, and the smallest otherwise (-).
    pub shrink_min: f64,
}

impl StepControl {
    /// Dormand–Prince 5(4): the 4th-order member sets the exponent; the safety 0.9 of Hairer,
    /// Nørsett and Wanner's `dopri5`.
    pub const DOPRI5: Self =
        Self { exponent: -0.2, safety: 0.9, grow_max: 5.0, grow_min: 0.2, shrink_max: 0.5, shrink_min: 0.1 };

    /// The Rosenbrock pair 2(3): the 2nd-order member sets the exponent; the safety 0.8 of
    /// Shampine & Reichelt's `ode23s` (its 1.25 on the estimate), whose pair this is.
    pub const ROS23: Self =
        Self { exponent: -1.0 / 3.0, safety: 0.8, grow_max: 5.0, grow_min: 0.2, shrink_max: 0.5, shrink_min: 0.1 };

    /// The factor on h after an accepted step with estimate `en`.
    #[inline]
    pub fn after_accept(&self, en: f64) -> f64 {
        if en == 0.0 {
            self.grow_max
        } else {
            (self.safety * en.powf(self.exponent)).clamp(self.grow_min, self.grow_max)
        }
    }

    /// The factor on h after a rejected step with estimate `en` (not finite: the state or the
    /// estimate blew up, and the step shrinks by the most).
    #[inline]
    pub fn after_reject(&self, en: f64) -> f64 {
        if en.is_finite() {
            (self.safety * en.powf(self.exponent)).clamp(self.shrink_min, self.shrink_max)
        } else {
            self.shrink_min
        }
    }
}

/// A step's last stages at a breakpoint sit this share of the step before it (-), on its left
/// side, so that the step and its error estimate see one smooth segment of the inputs.
pub(crate) const LEFT_LIMIT_SHARE: f64 = 1e-9;

/// The time a share [`LEFT_LIMIT_SHARE`] of h before the end of the step of size h from t:
/// where a step landing on a breakpoint evaluates its end.
#[inline]
pub(crate) fn left_of_end(t: f64, h: f64) -> f64 {
    t + h - LEFT_LIMIT_SHARE * h
}

/// Breakpoints at most this far past t (s) count as passed: one just landed on, within the
/// rounding of t + h.
pub(crate) const BREAKPOINT_PASSED_S: f64 = 1e-12;

/// DOPRI5 lands on a breakpoint that a step would end within this much of (s).
pub(crate) const LANDING_DOPRI5_S: f64 = 1e-12;
/// The Rosenbrock pair lands on a breakpoint that a step would end within this share of the
/// step (at least of 1e-9 s) of: relative, since its steps run from microseconds to seconds.
pub(crate) const LANDING_SHARE_ROS23: f64 = 1e-9;

/// The smallest step, relative to max(|t|, 1), before DOPRI5 reports an underflow (about 50
/// ulp of t). No reason is recorded for the Rosenbrock pair's larger [`UNDERFLOW_ROS23`]; both
/// only decide when a failing run gives up, never a step of a run that succeeds.
pub(crate) const UNDERFLOW_DOPRI5: f64 = 1e-14;
/// See [`UNDERFLOW_DOPRI5`].
pub(crate) const UNDERFLOW_ROS23: f64 = 1e-12;

/// The first step tried (s), unless `h_max` is smaller; the error control corrects it within a
/// few steps. (The explicit reference started ten times shorter than the implicit method from
/// the first; no reason is recorded.)
pub(crate) const FIRST_STEP_DOPRI5_S: f64 = 1e-4;
/// See [`FIRST_STEP_DOPRI5_S`].
pub(crate) const FIRST_STEP_ROS23_S: f64 = 1e-3;
