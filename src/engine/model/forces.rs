//! Shared pieces of the force evaluation: accumulating a force into rates and Jacobian rows.

use super::{Observation, WorkTerms};
use crate::engine::solver::Jacobian;

/// One evaluation's time and outputs, passed together to each force: the rates and partials,
/// the energy audit's power terms, and the observation when the pass fills one.
pub struct Pass<'p, 's> {
    /// Time (s).
    pub t: f64,
    /// Where the rates and partials go.
    pub sink: &'p mut Sink<'s>,
    /// The audit's power terms, summed over the forces.
    pub power: WorkTerms,
    /// The observation, when the pass fills one.
    pub obs: Option<&'p mut Observation>,
}

impl Pass<'_, '_> {
    /// The observation, reborrowed for one force.
    #[inline]
    pub fn obs(&mut self) -> Option<&mut Observation> {
        self.obs.as_deref_mut()
    }
}

/// Where rates and Jacobian entries go during one evaluation.
pub struct Sink<'a> {
    /// Rates of the u block.
    pub dudt: &'a mut [f64],
    /// Jacobian, when asked for.
    pub jac: Option<&'a mut Jacobian>,
}

impl Sink<'_> {
    /// Applies force `f` to rows `targets` (row, coefficient = lever/mass) with the force's
    /// partials `(column of y, ∂f/∂y)`.
    // Always inlined: the callers pass one or two targets and a handful of partials as arrays
    // of fixed length, and unrolled at the call the loops cost a fraction of a call.
    #[inline(always)]
    pub fn apply(&mut self, targets: &[(usize, f64)], f: f64, partials: &[(usize, f64)]) {
        for &(r, c) in targets {
            self.dudt[r] += c * f;
        }
        if let Some(j) = self.jac.as_deref_mut() {
            for &(r, c) in targets {
                j.add_scaled(r, c, partials);
            }
        }
    }
}
