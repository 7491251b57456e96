//! The spacing of a follower behind a leader or a standing obstacle (ptc.md "Spacing,
//! conservatively"): the follower at its `confidence` quantile, the leader at 1 − confidence,
//! a leader that does not stop credited with nothing, the required spacing never below the
//! safety margin, and the collision probability over independent draws of the two trains.

use super::distribution::{quantile, sorted, upper95};
use super::RunVerdict;
use crate::engine::text::{num, rounded};
use crate::engine::Prediction;
use serde::{Deserialize, Serialize};
use utoipa::ToSchema;

/// How much of the leader's braking is credited.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash, Serialize, Deserialize, ToSchema)]
#[serde(rename_all = "snake_case")]
pub enum Mode {
    /// The leader may stop dead: no credit for its braking.
    Absolute,
    /// The leader's own stopping distance is credited (the default).
    #[default]
    Relative,
}

/// The leader's credit (m): nothing in `absolute` mode or when it did not stop, else its
/// stopping distance.
pub fn leader_credit_m(mode: Mode, leader_stop_m: Option<f64>) -> f64 {
    match mode {
        Mode::Absolute => 0.0,
        Mode::Relative => leader_stop_m.unwrap_or(0.0),
    }
}

/// Required spacing (m): follower stop + margin − leader credit, never below the margin; `None`
/// when the follower does not stop (no gap is enough).
pub fn required_spacing_m(follower_stop_m: Option<f64>, leader_credit_m: f64, safety_margin_m: f64) -> Option<f64> {
    follower_stop_m.map(|stop| (stop + safety_margin_m - leader_credit_m).max(safety_margin_m))
}

/// The share of joint samples in which the follower's stop passes the leader's stopping point.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, ToSchema)]
pub struct CollisionProbability {
    /// Collisions / pairs (-).
    pub estimate: f64,
    /// One-sided 95 % upper bound (-): 3/n with no collision, else Clopper–Pearson.
    pub upper95: f64,
    /// Joint samples (pairs of independent follower and leader draws).
    pub pairs: usize,
    /// Pairs in which the follower passed the leader's stopping point (or did not stop).
    pub collisions: usize,
}

/// Collision probability from paired independent samples: the follower's stop (`None`: did not
/// stop, a collision) against the gap plus the leader's credit in that pair. `leader` holds one
/// stop per pair, or is empty for a standing obstacle (or a deterministic leader, `fixed_m`).
pub fn collision_probability(
    mode: Mode,
    gap_m: f64,
    follower: &[Option<f64>],
    leader: &[Option<f64>],
    fixed_leader_m: Option<f64>,
) -> CollisionProbability {
    let pairs = if leader.is_empty() { follower.len() } else { follower.len().min(leader.len()) };
    let collisions = (0..pairs)
        .filter(|&i| {
            let l = if leader.is_empty() { fixed_leader_m } else { leader[i] };
            match follower[i] {
                None => true,
                Some(f) => f > gap_m + leader_credit_m(mode, l),
            }
        })
        .count();
    CollisionProbability {
        estimate: if pairs == 0 { 0.0 } else { collisions as f64 / pairs as f64 },
        upper95: upper95(collisions, pairs),
        pairs,
        collisions,
    }
}

/// Spacing verdict.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Serialize, Deserialize, ToSchema)]
#[serde(rename_all = "snake_case")]
pub enum SpacingStatus {
    /// Margin at least the configured share of the required spacing, and the follower's runs
    /// stopped without a wheel sliding.
    Clear,
    /// Margin non-negative but below that share, or a wheel of the follower slid in a run
    /// behind the answer (its distance rests on a slide, [`crate::engine::ptc::verdict`]).
    Caution,
    /// Margin negative, or the follower does not stop.
    Violation,
}

/// A spacing question, its numbers checked.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SpacingQuestion {
    /// Gap from the follower's front to the obstacle or the leader's rear (m).
    pub gap_m: f64,
    /// Safety margin added to the follower's stopping distance (m).
    pub safety_margin_m: f64,
    /// How the leader's braking is credited.
    pub mode: Mode,
    /// Confidence (-): the follower at this quantile of its samples, the leader at 1 − it.
    pub confidence: f64,
    /// Share of the required spacing below which a non-negative margin is a caution (-).
    pub caution_share: f64,
}

/// The spacing answer's numbers and words.
#[derive(Clone, Debug, PartialEq)]
pub struct SpacingAnswer {
    /// Required spacing (m); `None` when the follower does not stop.
    pub required_spacing_m: Option<f64>,
    /// Gap − required spacing (m); `None` when the follower does not stop.
    pub margin_m: Option<f64>,
    /// The verdict, never `clear` on a follower's run that slid or did not stop.
    pub status: SpacingStatus,
    /// The verdict in words, with what it rests on.
    pub detail: String,
    /// The follower's stopping distance used (m): at `confidence` with samples, else nominal.
    pub follower_stopping_distance_m: Option<f64>,
    /// The leader's credit (m).
    pub leader_credit_m: f64,
    /// What the follower's runs behind the answer did.
    pub verdict: RunVerdict,
    /// With samples of the follower: the collision probability over joint draws.
    pub collision_probability: Option<CollisionProbability>,
    /// Either train's distance came from samples (the answer is at `confidence`).
    pub sampled: bool,
}

/// The verdict from the two stopping distances (m): required spacing, margin, status, words.
pub fn verdict(
    follower_stop_m: Option<f64>,
    leader_credit_m: f64,
    gap_m: f64,
    safety_margin_m: f64,
    caution_share: f64,
) -> (Option<f64>, Option<f64>, SpacingStatus, String) {
    let Some(stop) = follower_stop_m else {
        return (
            None,
            None,
            SpacingStatus::Violation,
            "the follower does not stop within the simulated distance and time: no gap is enough".to_string(),
        );
    };
    // A leader's credit can shorten the spacing to the safety margin, never below it.
    let required = required_spacing_m(Some(stop), leader_credit_m, safety_margin_m).unwrap_or(safety_margin_m);
    let margin = gap_m - required;
    let m = |x: f64| num(rounded(x, 1));
    let (status, detail) = if margin < 0.0 {
        (SpacingStatus::Violation, format!("the gap is {} m short of the required spacing", m(-margin)))
    } else if margin < caution_share * required {
        (
            SpacingStatus::Caution,
            format!("margin {} m is below {} % of the required spacing", m(margin), num(caution_share * 100.0)),
        )
    } else {
        (SpacingStatus::Clear, format!("margin {} m", m(margin)))
    };
    (Some(required), Some(margin), status, detail)
}

/// The spacing of a follower behind a leader (or a standing obstacle, `leader: None`) from
/// their predictions. A prediction with a distribution must carry its samples
/// (`return_samples`): the quantiles and the joint draws are taken from them.
pub fn assess(q: &SpacingQuestion, follower: &Prediction, leader: Option<&Prediction>) -> SpacingAnswer {
    fn samples(p: &Prediction) -> Option<&[Option<f64>]> {
        p.distribution.as_ref().map(|d| d.samples_m.as_slice())
    }
    let (f_samples, l_samples) = (samples(follower), leader.and_then(samples));
    let at = |s: Option<&[Option<f64>]>, nominal: Option<f64>, p: f64| match s {
        Some(s) => quantile(&sorted(s), p).stopping_distance_m,
        None => nominal,
    };
    let follower_stop = at(f_samples, follower.stopping_distance_m, q.confidence);
    let runs = RunVerdict::behind(follower, follower_stop);
    let leader_stop = leader.and_then(|l| at(l_samples, l.stopping_distance_m, 1.0 - q.confidence));
    // A leader that does not stop earns no credit: where it ends up is not known.
    let credit = if leader.is_some() { leader_credit_m(q.mode, leader_stop) } else { 0.0 };
    let (required_spacing_m, margin_m, status, mut detail) =
        verdict(follower_stop, credit, q.gap_m, q.safety_margin_m, q.caution_share);
    let status = runs.guard(status, SpacingStatus::Caution);
    if let Some(c) = runs.caveat() {
        detail.push_str("; ");
        detail.push_str(&c);
    }
    if leader.is_some() && leader_stop.is_none() && q.mode == Mode::Relative {
        detail.push_str("; the leader does not stop, so it is credited with no braking distance");
    }
    let collision_probability = f_samples.map(|f| {
        let fixed = leader.and_then(|l| l.stopping_distance_m);
        let l = if leader.is_some() { l_samples.unwrap_or_default() } else { &[] };
        collision_probability(q.mode, q.gap_m, f, l, if leader.is_some() { fixed } else { None })
    });
    SpacingAnswer {
        required_spacing_m,
        margin_m,
        status,
        detail,
        follower_stopping_distance_m: follower_stop,
        leader_credit_m: credit,
        verdict: runs,
        collision_probability,
        sampled: f_samples.is_some() || l_samples.is_some(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_rules_of_ptc_md() {
        // A leader that does not stop earns no credit; absolute mode credits nothing.
        assert_eq!(leader_credit_m(Mode::Relative, None), 0.0);
        assert_eq!(leader_credit_m(Mode::Absolute, Some(800.0)), 0.0);
        assert_eq!(leader_credit_m(Mode::Relative, Some(800.0)), 800.0);
        // Never below the safety margin.
        assert_eq!(required_spacing_m(Some(1000.0), 5000.0, 100.0), Some(100.0));
        assert_eq!(required_spacing_m(Some(1000.0), 0.0, 100.0), Some(1100.0));
        assert_eq!(required_spacing_m(None, 0.0, 100.0), None);
    }

    #[test]
    fn collisions_count_pairs_and_bound() {
        let f = [Some(900.0), Some(1100.0), None, Some(500.0)];
        let l = [Some(50.0), Some(50.0), Some(50.0), None];
        let c = collision_probability(Mode::Relative, 1000.0, &f, &l, None);
        assert_eq!((c.pairs, c.collisions), (4, 2));
        let c = collision_probability(Mode::Absolute, 2000.0, &[Some(1.0); 100], &[], None);
        assert_eq!((c.collisions, c.upper95), (0, 0.03));
    }

    #[test]
    fn verdicts() {
        let (r, m, s, _) = verdict(Some(1000.0), 0.0, 2500.0, 100.0, 0.1);
        assert_eq!((r, m, s), (Some(1100.0), Some(1400.0), SpacingStatus::Clear));
        let (_, m, s, _) = verdict(Some(1000.0), 0.0, 1150.0, 100.0, 0.1);
        assert_eq!((m, s), (Some(50.0), SpacingStatus::Caution));
        let (_, m, s, _) = verdict(Some(1000.0), 0.0, 1000.0, 100.0, 0.1);
        assert_eq!((m, s), (Some(-100.0), SpacingStatus::Violation));
        let (r, _, s, _) = verdict(Some(1000.0), 800.0, 400.0, 100.0, 0.1);
        assert_eq!((r, s), (Some(300.0), SpacingStatus::Clear));
        // A leader's credit never takes the required spacing below the safety margin.
        let (r, _, _, _) = verdict(Some(1000.0), 5000.0, 400.0, 100.0, 0.1);
        assert_eq!(r, Some(100.0));
        let (_, _, _, d) = verdict(Some(1000.0), 0.0, 1e308, 100.0, 0.1);
        assert!(d.len() < 40, "{d}");
        let (r, m, s, d) = verdict(None, 0.0, 1e6, 0.0, 0.1);
        assert_eq!((r, m, s), (None, None, SpacingStatus::Violation));
        assert!(d.contains("does not stop"));
    }
}
