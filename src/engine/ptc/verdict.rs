//! What the runs behind an answer did, and the one rule that follows: an answer that rests on a
//! run in which a wheel slid or a train that did not stop (it has no distance) is never
//! `clear`, whichever PTC question it answers. A slide's distance counts the sliding wheel's
//! falling friction (model m7, docs/contact.md), but at dry-rail parameters from one source,
//! for a wheel that flats as it slides and a brake that asked more than the rail gives: a
//! distance that rests on a slide is not one to act on as clear.

use crate::engine::prediction::{NotStoppedReason, Prediction};
use serde::{Deserialize, Serialize};
use utoipa::ToSchema;

/// What the runs an answer rests on did.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize, ToSchema)]
pub struct RunVerdict {
    /// Every run reached the target speed (a train that did not has no distance).
    pub stopped: bool,
    /// Why a run did not, when one did not.
    pub not_stopped_reason: Option<NotStoppedReason>,
    /// A wheel slid in a run: the brakes asked more than the rail gives, and the distance rests
    /// on the slide (see the module's rule).
    pub wheel_lockup: bool,
    /// Vehicles (0-based, front first) with a wheel that slid in any of the runs.
    pub lockup_vehicles: Vec<usize>,
    /// Runs this verdict covers.
    pub runs: usize,
}

impl RunVerdict {
    /// The verdict of one run.
    pub fn of(p: &Prediction) -> Self {
        Self {
            stopped: p.stopping_distance_m.is_some(),
            not_stopped_reason: p.not_stopped_reason,
            wheel_lockup: p.wheel_lockup,
            lockup_vehicles: p.lockup_vehicles.clone(),
            runs: 1,
        }
    }

    /// What the runs behind an answer that uses `used_m` of this prediction did: its nominal
    /// run and, with a distribution whose samples were returned, the draw whose distance is
    /// the one used (`stopped: false` when no draw has it: the quantile fell among draws that
    /// did not stop).
    pub fn behind(p: &Prediction, used_m: Option<f64>) -> Self {
        let nominal = Self::of(p);
        let Some(d) = p.distribution.as_ref() else { return nominal };
        match used_m.and_then(|u| d.samples_m.iter().position(|&x| x == Some(u))) {
            Some(i) => {
                let vehicles = d.samples_lockup_vehicles.get(i).cloned().unwrap_or_default();
                let draw = Self {
                    stopped: true,
                    not_stopped_reason: None,
                    wheel_lockup: !vehicles.is_empty(),
                    lockup_vehicles: vehicles,
                    runs: 1,
                };
                nominal.and(&draw)
            }
            None => Self { stopped: false, ..nominal },
        }
    }

    /// Both verdicts together: stopped only if both did, slid if either did.
    pub fn and(mut self, other: &RunVerdict) -> Self {
        if self.runs == 0 {
            return other.clone();
        }
        if other.runs == 0 {
            return self;
        }
        self.stopped &= other.stopped;
        self.not_stopped_reason = self.not_stopped_reason.or(other.not_stopped_reason);
        self.wheel_lockup |= other.wheel_lockup;
        self.lockup_vehicles.extend_from_slice(&other.lockup_vehicles);
        self.lockup_vehicles.sort_unstable();
        self.lockup_vehicles.dedup();
        self.runs += other.runs;
        self
    }

    /// Whether the runs can be trusted for a `clear`: they stopped and no wheel slid.
    pub fn trusted(&self) -> bool {
        self.stopped && !self.wheel_lockup
    }

    /// `status`, raised to at least `floor` when the runs cannot be trusted: the one rule that
    /// keeps every PTC verdict off `clear` on a slide or a train that did not stop.
    pub fn guard<S: Ord>(&self, status: S, floor: S) -> S {
        if self.trusted() {
            status
        } else {
            status.max(floor)
        }
    }

    /// The verdict in words, for a detail line; empty when the runs can be trusted.
    pub fn caveat(&self) -> Option<String> {
        if !self.stopped {
            return Some("a run behind this answer did not stop: it has no distance".to_string());
        }
        self.wheel_lockup.then(|| {
            format!(
                "a wheel slid in a run behind this answer (vehicles {:?}): its distance rests on a slide",
                self.lockup_vehicles
            )
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn untrusted_runs_are_never_clear() {
        let ok = RunVerdict { stopped: true, runs: 1, ..Default::default() };
        let slid = RunVerdict { wheel_lockup: true, lockup_vehicles: vec![3], ..ok.clone() };
        assert_eq!(ok.guard(0, 1), 0);
        assert_eq!(slid.guard(0, 1), 1);
        assert_eq!(slid.guard(2, 1), 2);
        assert_eq!(RunVerdict { stopped: false, ..ok.clone() }.guard(0, 1), 1);
        let both = ok.clone().and(&slid);
        assert_eq!((both.wheel_lockup, both.lockup_vehicles.clone(), both.runs), (true, vec![3], 2));
        assert!(ok.caveat().is_none() && both.caveat().is_some_and(|c| c.contains("[3]")));
    }
}
