//! `POST /spacing`: is the gap to the train ahead (or a standing obstacle) enough?

use crate::api::error::num;
use crate::api::{bounds, PredictRequest, RequestError};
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
}

/// Spacing verdict.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, ToSchema)]
#[serde(rename_all = "snake_case")]
pub enum SpacingStatus {
    /// Margin at least the configured share of the required spacing.
    Clear,
    /// Margin non-negative but below that share.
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
    let required = (stop + safety_margin_m - leader_credit_m).max(safety_margin_m);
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
    let follower = async { state.predict(req.follower, Placement::Admit).await.map_err(|e| prefixed("follower", e)) };
    let leader = async {
        match req.leader {
            Some(l) => state.predict(l, Placement::Admit).await.map(Some).map_err(|e| prefixed("leader", e)),
            None => Ok(None),
        }
    };
    let (follower, leader) = tokio::join!(follower, leader);
    let (follower, leader) = (follower?, leader?);
    // A leader that does not stop earns no credit: where it ends up is not known.
    let credit = leader.as_ref().and_then(|l| l.prediction.stopping_distance_m).unwrap_or(0.0);
    let share = state.settings.spacing.caution_share;
    let (required_spacing_m, margin_m, status, mut detail) =
        assess(follower.prediction.stopping_distance_m, credit, gap_m, safety_margin_m, share);
    if leader.as_ref().is_some_and(|l| !l.prediction.stopped) {
        detail.push_str("; the leader does not stop, so it is credited with no braking distance");
    }
    Ok(axum::Json(SpacingResponse {
        required_spacing_m,
        margin_m,
        status,
        detail,
        caution_share: share,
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
