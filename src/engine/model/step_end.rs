//! The observation made by the evaluation at a step's end, kept for the observer.
//!
//! The integrator evaluates the model at every step's end for its error estimate (and, with
//! the pair, the next Jacobian); an accepted step is then observed at that same (t, y). The
//! observation needs the same pass, so the models fill it there and hand it over instead of
//! evaluating a second time (about a tenth of a 4-car MRAC stop).

use super::Observation;
use crate::engine::solver::Jacobian;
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

    /// Whether the kept observation was read, and made at state y (at any time): the observer
    /// reads a landing's left limit there, then its right side at the same y.
    pub(crate) fn read_at(&self, y: &[f64]) -> bool {
        let k = self.0.borrow();
        !k.unread && k.y == y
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

/// The rates (and, where asked, the Jacobian) of the last evaluation the model made for an
/// observation of its own (where the observer reads a point no step ended on with its pass:
/// a landing's right side, trace samples), kept for the solver. After a landing the solver
/// asks for the rates on the breakpoint's right side, then for the Jacobian there, at the
/// point the observer has just read: one pass served three times (7 % of a 100-car hybrid
/// stop's instructions, a hundred landings on the wagons' brake onsets).
#[derive(Default)]
pub(crate) struct ObservedRates(RefCell<KeptRates>);

#[derive(Default)]
struct KeptRates {
    t_s: f64,
    y: Vec<f64>,
    /// The u block's rates at (t, y).
    du: Vec<f64>,
    /// The Jacobian there, when the pass made one.
    jac: Jacobian,
    with_jacobian: bool,
    /// Whether they are still the model's at (t, y): not yet handed over, and no discrete state
    /// switched since ([`ObservedRates::forget`]).
    valid: bool,
}

impl ObservedRates {
    /// Runs `eval` on zeroed rates of length `n_u` (and the Jacobian when `with_jacobian`) and
    /// keeps what it finds as the model's at (t, y).
    pub(crate) fn fill(
        &self,
        t_s: f64,
        y: &[f64],
        n_u: usize,
        with_jacobian: bool,
        eval: impl FnOnce(&mut [f64], Option<&mut Jacobian>),
    ) {
        let mut k = self.0.borrow_mut();
        let KeptRates { du, jac, .. } = &mut *k;
        du.clear();
        du.resize(n_u, 0.0);
        if with_jacobian {
            jac.begin();
            eval(du, Some(jac));
            jac.finish();
        } else {
            eval(du, None);
        }
        k.t_s = t_s;
        k.y.clear();
        k.y.extend_from_slice(y);
        k.with_jacobian = with_jacobian;
        k.valid = true;
    }

    /// Drops what is kept: a discrete state of the model (a wheel's lock) changed, so the
    /// same (t, y) no longer gives it.
    pub(crate) fn forget(&self) {
        self.0.borrow_mut().valid = false;
    }

    /// Copies the kept rates into `du`, and the kept Jacobian into `jac` when asked, if they
    /// were found at exactly (t, y), are still valid and a Jacobian was made if one is asked;
    /// whether they were. What is handed over is dropped, but for the rates of a pass that
    /// made a Jacobian too: the solver's next pass at the point wants both.
    pub(crate) fn take(&self, t_s: f64, y: &[f64], du: &mut [f64], jac: Option<&mut Jacobian>) -> bool {
        let mut k = self.0.borrow_mut();
        let hit = k.valid && (jac.is_none() || k.with_jacobian) && k.t_s == t_s && k.y == y && k.du.len() == du.len();
        if hit {
            du.copy_from_slice(&k.du);
            match jac {
                Some(j) => {
                    j.copy_entries_from(&k.jac);
                    k.valid = false;
                }
                None => k.valid = k.with_jacobian,
            }
        }
        hit
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A pass of a two-rate system: rates (4, 5), and with the Jacobian the entries (0, 1) = 6
    /// and (1, 0) = 7.
    fn pass(du: &mut [f64], jac: Option<&mut Jacobian>) {
        du.copy_from_slice(&[4.0, 5.0]);
        if let Some(j) = jac {
            j.add(0, 1, 6.0);
            j.add(1, 0, 7.0);
        }
    }

    #[test]
    fn rates_served_once_at_their_own_point_until_forgotten() {
        let r = ObservedRates::default();
        let mut du = [0.0; 2];
        let mut j = Jacobian::default();
        r.fill(1.0, &[2.0, 3.0], 2, false, pass);
        assert!(!r.take(1.0, &[2.0, 3.5], &mut du, None), "another state");
        assert!(!r.take(1.5, &[2.0, 3.0], &mut du, None), "another time");
        assert!(!r.take(1.0, &[2.0, 3.0], &mut du, Some(&mut j)), "no Jacobian made");
        assert!(r.take(1.0, &[2.0, 3.0], &mut du, None));
        assert_eq!(du, [4.0, 5.0]);
        assert!(!r.take(1.0, &[2.0, 3.0], &mut du, None), "served once");
        r.fill(1.0, &[2.0, 3.0], 2, false, pass);
        r.forget();
        assert!(!r.take(1.0, &[2.0, 3.0], &mut du, None), "a switch since");
    }

    #[test]
    fn a_pass_with_its_jacobian_serves_the_rates_then_both() {
        let r = ObservedRates::default();
        let mut du = [0.0; 2];
        r.fill(1.0, &[2.0, 3.0], 2, true, pass);
        assert!(r.take(1.0, &[2.0, 3.0], &mut du, None), "the rates");
        // The solver's Jacobian, its pattern recorded by an earlier pass of its own.
        let mut j = Jacobian::default();
        j.begin();
        pass(&mut [0.0; 2], Some(&mut j));
        j.finish();
        j.vals.iter_mut().for_each(|v| *v = 0.0);
        j.begin();
        du = [0.0; 2];
        assert!(r.take(1.0, &[2.0, 3.0], &mut du, Some(&mut j)), "then both");
        j.finish();
        assert_eq!((du, j.vals.as_slice()), ([4.0, 5.0], [6.0, 7.0].as_slice()));
        assert!(!r.take(1.0, &[2.0, 3.0], &mut du, None), "handed over");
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
