//! The observation made by the evaluation at a step's end, kept for the observer.
//!
//! The integrator evaluates the model at every step's end for its error estimate (and, with
//! the pair, the next Jacobian); an accepted step is then observed at that same (t, y). The
//! observation needs the same pass, so the models fill it there and hand it over instead of
//! evaluating a second time (about a tenth of a 4-car MRAC stop).

use super::Observation;
use std::cell::RefCell;

/// The last step-end observation and where it was made. A cache behind a `RefCell`: the
/// solver sees a model through `&self`, and one run's model never leaves its thread.
#[derive(Default)]
pub(crate) struct StepEndObservation(RefCell<Kept>);

#[derive(Default)]
struct Kept {
    t_s: f64,
    y: Vec<f64>,
    obs: Observation,
    /// Whether `obs` is still unread: it is handed over, not copied.
    unread: bool,
}

impl StepEndObservation {
    /// Runs `fill` on the kept observation and records that it belongs to (t, y).
    pub(crate) fn keep(&self, t_s: f64, y: &[f64], fill: impl FnOnce(&mut Observation)) {
        let mut k = self.0.borrow_mut();
        fill(&mut k.obs);
        k.t_s = t_s;
        k.y.clear();
        k.y.extend_from_slice(y);
        k.unread = true;
    }

    /// Swaps the kept observation into `o` if it was made at exactly (t, y) and not read yet;
    /// whether it was.
    pub(crate) fn take(&self, t_s: f64, y: &[f64], o: &mut Observation) -> bool {
        let mut k = self.0.borrow_mut();
        let hit = k.unread && k.t_s == t_s && k.y == y;
        if hit {
            k.unread = false;
            std::mem::swap(&mut k.obs, o);
        }
        hit
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hands_over_once_and_only_at_its_own_point() {
        let c = StepEndObservation::default();
        c.keep(1.0, &[2.0, 3.0], |o| o.shoe_force_n = 7.0);
        let mut o = Observation::default();
        assert!(!c.take(1.0, &[2.0, 3.5], &mut o), "another state");
        assert!(!c.take(1.5, &[2.0, 3.0], &mut o), "another time");
        assert!(c.take(1.0, &[2.0, 3.0], &mut o));
        assert_eq!(o.shoe_force_n, 7.0);
        assert!(!c.take(1.0, &[2.0, 3.0], &mut o), "read once");
    }
}
