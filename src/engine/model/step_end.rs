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

/// The rates of the last evaluation the model made for an observation of its own (where the
/// observer reads a point no step ended on with its pass: both sides of a landing, trace
/// samples), kept for the solver. After a landing the solver asks for the rates on the
/// breakpoint's right side at the point the observer has just read there: one pass served
/// twice (about 4 % of a 100-car hybrid stop, a hundred landings on the wagons' brake onsets).
#[derive(Default)]
pub(crate) struct ObservedRates(RefCell<KeptRates>);

#[derive(Default)]
struct KeptRates {
    t_s: f64,
    y: Vec<f64>,
    /// The u block's rates at (t, y).
    du: Vec<f64>,
    /// Whether they are still the model's at (t, y): not yet handed over, and no discrete state
    /// switched since ([`ObservedRates::forget`]).
    valid: bool,
}

impl ObservedRates {
    /// Keeps the rates `du` found at (t, y).
    pub(crate) fn keep(&self, t_s: f64, y: &[f64], du: &[f64]) {
        let mut k = self.0.borrow_mut();
        k.t_s = t_s;
        k.y.clear();
        k.y.extend_from_slice(y);
        k.du.clear();
        k.du.extend_from_slice(du);
        k.valid = true;
    }

    /// Drops the kept rates: a discrete state of the model (a wheel's lock) changed, so the
    /// same (t, y) no longer gives them.
    pub(crate) fn forget(&self) {
        self.0.borrow_mut().valid = false;
    }

    /// Copies the kept rates into `du` if they were found at exactly (t, y) and are still
    /// valid, once; whether they were.
    pub(crate) fn take(&self, t_s: f64, y: &[f64], du: &mut [f64]) -> bool {
        let mut k = self.0.borrow_mut();
        let hit = k.valid && k.t_s == t_s && k.y == y && k.du.len() == du.len();
        if hit {
            k.valid = false;
            du.copy_from_slice(&k.du);
        }
        hit
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rates_served_once_at_their_own_point_until_forgotten() {
        let r = ObservedRates::default();
        let mut du = [0.0; 2];
        r.keep(1.0, &[2.0, 3.0], &[4.0, 5.0]);
        assert!(!r.take(1.0, &[2.0, 3.5], &mut du), "another state");
        assert!(!r.take(1.5, &[2.0, 3.0], &mut du), "another time");
        assert!(r.take(1.0, &[2.0, 3.0], &mut du));
        assert_eq!(du, [4.0, 5.0]);
        assert!(!r.take(1.0, &[2.0, 3.0], &mut du), "served once");
        r.keep(1.0, &[2.0, 3.0], &[4.0, 5.0]);
        r.forget();
        assert!(!r.take(1.0, &[2.0, 3.0], &mut du), "a switch since");
    }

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
