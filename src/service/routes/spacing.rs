//! `POST /spacing`: is the gap to the train ahead (or a standing obstacle) enough?

use crate::api::error::num;
use crate::api::request::uncertainty::DEFAULT_SEED;
use crate::api::{bounds, PredictRequest, RequestError};
use crate::engine::ptc::distribution::{quantile, sorted};
use crate::engine::ptc::spacing::{self as rules, CollisionProbability, Mode};
use crate::engine::ptc::RunVerdict;
use crate::service::error::{Problem, ServiceError};
use crate::service::extract::Json;
use crate::service::state::{Placement, PredictionResponse, SharedState};
use axum::extract::State;
use serde::{Deserialize, Serialize};
use utoipa::ToSchema;

/// A follower, the gap ahead of it and the safety margin; optionally the leader.
#[derive(Clone, Debug, Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct SpacingRequest {
    /// The following train.
    pub follower: PredictRequest,
    /// Gap from the follower's front to the obstacle or the leader's rear (m).
    pub gap_m: f64,
    /// Safety margin added to the follower's stopping distance (m); the required spacing is
    /// never less than it.
    pub safety_margin_m: f64,
    /// The leading train, braking at the same moment; absent: a standing obstacle.
    pub leader: Option<PredictRequest>,
    /// `relative` (default): the leader's stopping distance is credited; `absolute`: the leader
    /// may stop dead, no credit.
    pub mode: Option<Mode>,
    /// Confidence (-), in (0, 1), default 0.95: with `uncertainty`, the follower is taken at
    /// this quantile of its stopping distance and the leader at 1 − confidence.
    pub confidence: Option<f64>,
}

/// Default confidence of a spacing question (-).
pub const DEFAULT_CONFIDENCE: f64 = 0.95;

/// Spacing verdict.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Serialize, Deserialize, ToSchema)]
#[serde(rename_all = "snake_case")]
pub enum SpacingStatus {
    /// Margin at least the configured share of the required spacing, and the follower's runs
    /// stopped without a wheel sliding.
    Clear,
    /// Margin non-negative but below that share, or a wheel of the follower slid in a run
    /// behind the answer (its distance is optimistic).
    Caution,
    /// Margin negative, or the follower does not stop.
    Violation,
}

/// The spacing answer.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, ToSchema)]
pub struct SpacingResponse {
    /// follower stopping distance + safety margin − leader stopping distance (m), at least the
    /// safety margin; null when the follower does not stop.
    pub required_spacing_m: Option<f64>,
    /// gap − required spacing (m); null when the follower does not stop.
    pub margin_m: Option<f64>,
    /// The verdict.
    pub status: SpacingStatus,
    /// The verdict in words.
    pub detail: String,
    /// The share of the required spacing below which the margin is a caution.
    pub caution_share: f64,
    /// How the leader was credited.
    pub mode: Mode,
    /// The confidence the stopping distances were taken at; null when neither train has an
    /// uncertainty (nominal answers).
    pub confidence: Option<f64>,
    /// The follower's stopping distance used (m): its `confidence` quantile with uncertainty,
    /// else the nominal one; null when it does not stop.
    pub follower_stopping_distance_m: Option<f64>,
    /// The leader's credit (m): its 1 − confidence quantile (or nominal) stopping distance in
    /// `relative` mode, 0 in `absolute` mode, when there is no leader or it does not stop.
    pub leader_credit_m: f64,
    /// The follower's runs behind the answer (its nominal run and, with uncertainty, the draw at
    /// its quantile) all stopped.
    pub stopped: bool,
    /// A wheel slid in one of those runs: the follower's distance is optimistic, and the verdict
    /// is never `clear`.
    pub wheel_lockup: bool,
    /// Vehicles of the follower (0-based, front first) that slid in those runs.
    pub lockup_vehicles: Vec<usize>,
    /// With uncertainty on the follower: the share of joint samples (follower draw i against
    /// leader draw i, independent) in which the follower's stop passes the leader's stopping
    /// point (or the obstacle), with its one-sided 95 % upper bound.
    #[serde(skip_serializing_if = "Option::is_none", default)]
    pub collision_probability: Option<CollisionProbability>,
    /// The follower's prediction.
    pub follower: PredictionResponse,
    /// The leader's prediction, when a leader was given.
    #[serde(skip_serializing_if = "Option::is_none", default)]
    pub leader: Option<PredictionResponse>,
}

fn prefixed(prefix: &str, e: ServiceError) -> ServiceError {
    match e {
        ServiceError::Invalid(r) => {
            ServiceError::Invalid(RequestError { field: format!("{prefix}.{}", r.field), message: r.message })
        }
        other => other,
    }
}

/// The verdict from the two stopping distances (m).
pub fn assess(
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
    let required = rules::required_spacing_m(Some(stop), leader_credit_m, safety_margin_m).unwrap_or(safety_margin_m);
    let margin = gap_m - required;
    let m = |x: f64| num((x * 10.0).round() / 10.0);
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

/// Checks the spacing between a follower and a standing obstacle or a braking leader.
#[utoipa::path(
    post,
    path = "/spacing",
    security((), ("bearer" = [])),
    tag = "spacing",
    request_body = SpacingRequest,
    responses(
        (status = 200, description = "Required spacing, margin and verdict", body = SpacingResponse),
        (status = 400, description = "Malformed JSON, wrong type, missing or unknown field; `field` names it", body = Problem, content_type = "application/problem+json"),
        (status = 401, description = "Authentication is on (`auth.tokens`) and the request has no valid bearer token", body = Problem, content_type = "application/problem+json",
            headers(("WWW-Authenticate" = String, description = "`Bearer`"))),
        (status = 413, description = "Body larger than the configured limit", body = Problem, content_type = "application/problem+json"),
        (status = 408, description = "The body did not arrive within `server.body_timeout_s`", body = Problem, content_type = "application/problem+json"),
        (status = 415, description = "The body is not declared as JSON (`content-type: application/json`)", body = Problem, content_type = "application/problem+json"),
        (status = 422, description = "Out of bounds; `field` names it (prefixed `follower.` or `leader.`)", body = Problem, content_type = "application/problem+json"),
        (status = 500, description = "Internal error (details are logged)", body = Problem, content_type = "application/problem+json"),
        (status = 503, description = "Simulation pool full", body = Problem, content_type = "application/problem+json",
            headers(("Retry-After" = u64, description = "Seconds to wait before retrying"))),
        (status = 504, description = "Simulation exceeded its wall-time budget", body = Problem, content_type = "application/problem+json"),
    )
)]
pub async fn post_spacing(
    State(state): State<SharedState>,
    Json(req): Json<SpacingRequest>,
) -> Result<axum::Json<SpacingResponse>, ServiceError> {
    let gap_m = bounds::GAP_M.check("gap_m", req.gap_m)?;
    let safety_margin_m = bounds::SAFETY_MARGIN_M.check("safety_margin_m", req.safety_margin_m)?;
    let confidence = bounds::CONFIDENCE.check("confidence", req.confidence.unwrap_or(DEFAULT_CONFIDENCE))?;
    let mode = req.mode.unwrap_or_default();
    let (mut follower_req, mut leader_req) = (req.follower, req.leader);
    // The samples are needed for the quantiles and the joint draws; returned only if asked.
    let mut keep = [false, false];
    let mut seeds = [None, None];
    for (i, r) in [Some(&mut follower_req), leader_req.as_mut()].into_iter().enumerate() {
        if let Some(u) = r.and_then(|r| r.uncertainty.as_mut()) {
            keep[i] = u.return_samples.unwrap_or(false);
            u.return_samples = Some(true);
            seeds[i] = Some(u.seed.unwrap_or(DEFAULT_SEED));
        }
    }
    // Independent draws of the two trains: equal seeds would draw the same factors for both.
    let mut reseeded = false;
    if let ([Some(f), Some(l)], Some(u)) = (seeds, leader_req.as_mut().and_then(|r| r.uncertainty.as_mut())) {
        if f == l {
            u.seed = Some(l.wrapping_add(1));
            reseeded = true;
        }
    }
    // Sampled trains run in the pool's sampled lane, one job at a time: the two trains of one
    // question run one after the other (side by side, the second would only wait for the
    // first's turn). Single runs go side by side.
    let sampled = follower_req.uncertainty.is_some() || leader_req.as_ref().is_some_and(|l| l.uncertainty.is_some());
    let follower = async { state.predict(follower_req, Placement::Admit).await.map_err(|e| prefixed("follower", e)) };
    let leader = async {
        match leader_req {
            Some(l) => state.predict(l, Placement::Admit).await.map(Some).map_err(|e| prefixed("leader", e)),
            None => Ok(None),
        }
    };
    // A follower that failed ends the question: the leader is not run (sampled), or its run
    // is dropped and so cancelled (side by side).
    let (mut follower, mut leader) = if sampled {
        let f = follower.await?;
        (f, leader.await?)
    } else {
        tokio::try_join!(follower, leader)?
    };
    let samples = |p: &PredictionResponse| p.prediction.distribution.as_ref().map(|d| d.samples_m.clone());
    let (f_samples, l_samples) = (samples(&follower), leader.as_ref().and_then(samples));
    let at = |s: &Option<Vec<Option<f64>>>, nominal: Option<f64>, p: f64| match s {
        Some(s) => quantile(&sorted(s), p).stopping_distance_m,
        None => nominal,
    };
    let follower_stop = at(&f_samples, follower.prediction.stopping_distance_m, confidence);
    let verdict = RunVerdict::behind(&follower.prediction, follower_stop);
    let leader_stop = leader.as_ref().and_then(|l| at(&l_samples, l.prediction.stopping_distance_m, 1.0 - confidence));
    // A leader that does not stop earns no credit: where it ends up is not known.
    let credit = if leader.is_some() { rules::leader_credit_m(mode, leader_stop) } else { 0.0 };
    let share = state.settings.spacing.caution_share;
    let (required_spacing_m, margin_m, status, mut detail) =
        assess(follower_stop, credit, gap_m, safety_margin_m, share);
    let status = verdict.guard(status, SpacingStatus::Caution);
    if let Some(c) = verdict.caveat() {
        detail.push_str("; ");
        detail.push_str(&c);
    }
    if leader.is_some() && leader_stop.is_none() && mode == Mode::Relative {
        detail.push_str("; the leader does not stop, so it is credited with no braking distance");
    }
    if reseeded {
        detail.push_str("; the leader's seed was the follower's, so it was drawn with seed + 1 for independent draws");
    }
    let collision_probability = f_samples.as_ref().map(|f| {
        let fixed = leader.as_ref().and_then(|l| l.prediction.stopping_distance_m);
        let l = if leader.is_some() { l_samples.clone().unwrap_or_default() } else { Vec::new() };
        rules::collision_probability(mode, gap_m, f, &l, if leader.is_some() { fixed } else { None })
    });
    let sampled = f_samples.is_some() || l_samples.is_some();
    for (p, keep) in [Some(&mut follower), leader.as_mut()].into_iter().zip(keep) {
        if let Some(d) = p.and_then(|p| p.prediction.distribution.as_mut()) {
            if !keep {
                d.samples_m.clear();
                d.samples_lockup_vehicles.clear();
            }
        }
    }
    Ok(axum::Json(SpacingResponse {
        required_spacing_m,
        margin_m,
        status,
        detail,
        caution_share: share,
        mode,
        confidence: sampled.then_some(confidence),
        follower_stopping_distance_m: follower_stop,
        leader_credit_m: credit,
        stopped: verdict.stopped,
        wheel_lockup: verdict.wheel_lockup,
        lockup_vehicles: verdict.lockup_vehicles,
        collision_probability,
        follower,
        leader,
    }))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn verdicts() {
        let (r, m, s, _) = assess(Some(1000.0), 0.0, 2500.0, 100.0, 0.1);
        assert_eq!((r, m, s), (Some(1100.0), Some(1400.0), SpacingStatus::Clear));
        let (_, m, s, _) = assess(Some(1000.0), 0.0, 1150.0, 100.0, 0.1);
        assert_eq!((m, s), (Some(50.0), SpacingStatus::Caution));
        let (_, m, s, _) = assess(Some(1000.0), 0.0, 1000.0, 100.0, 0.1);
        assert_eq!((m, s), (Some(-100.0), SpacingStatus::Violation));
        let (r, _, s, _) = assess(Some(1000.0), 800.0, 400.0, 100.0, 0.1);
        assert_eq!((r, s), (Some(300.0), SpacingStatus::Clear));
        // A leader's credit never takes the required spacing below the safety margin.
        let (r, _, _, _) = assess(Some(1000.0), 5000.0, 400.0, 100.0, 0.1);
        assert_eq!(r, Some(100.0));
        let (_, _, _, d) = assess(Some(1000.0), 0.0, 1e308, 100.0, 0.1);
        assert!(d.len() < 40, "{d}");
        let (r, m, s, d) = assess(None, 0.0, 1e6, 0.0, 0.1);
        assert_eq!((r, m, s), (None, None, SpacingStatus::Violation));
        assert!(d.contains("does not stop"));
    }
}
