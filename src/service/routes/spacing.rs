//! `POST /spacing`: is the gap to the train ahead (or a standing obstacle) enough?

use crate::api::request::uncertainty::DEFAULT_SEED;
use crate::api::{bounds, PredictRequest};
pub use crate::engine::ptc::spacing::SpacingStatus;
use crate::engine::ptc::spacing::{self, CollisionProbability, Mode, SpacingQuestion};
use crate::service::error::responses::{BodyProblems, CommonProblems, PoolProblems};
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

pub use crate::engine::ptc::DEFAULT_CONFIDENCE;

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
    /// A wheel slid in one of those runs: the follower's distance rests on a slide, and the
    /// verdict is never `clear`.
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
        (status = 422, description = "Out of bounds; `field` names it (prefixed `follower.` or `leader.`)", body = Problem, content_type = "application/problem+json"),
        CommonProblems, BodyProblems, PoolProblems,
    )
)]
pub async fn post_spacing(
    State(state): State<SharedState>,
    Json(req): Json<SpacingRequest>,
) -> Result<axum::Json<SpacingResponse>, ServiceError> {
    let q = SpacingQuestion {
        gap_m: bounds::GAP_M.check("gap_m", req.gap_m)?,
        safety_margin_m: bounds::SAFETY_MARGIN_M.check("safety_margin_m", req.safety_margin_m)?,
        mode: req.mode.unwrap_or_default(),
        confidence: bounds::CONFIDENCE.check("confidence", req.confidence.unwrap_or(DEFAULT_CONFIDENCE))?,
        caution_share: state.settings.spacing.caution_share,
    };
    let Pair { follower, leader, keep_samples, reseeded } = Pair::new(req.follower, req.leader);
    let (mut follower, mut leader) = run_pair(&state, follower, leader).await?;
    let a = spacing::assess(&q, &follower.prediction, leader.as_ref().map(|l| &l.prediction));
    let mut detail = a.detail;
    if reseeded {
        detail.push_str("; the leader's seed was the follower's, so it was drawn with seed + 1 for independent draws");
    }
    for (p, keep) in [Some(&mut follower), leader.as_mut()].into_iter().zip(keep_samples) {
        if let Some(d) = p.and_then(|p| p.prediction.distribution.as_mut()).filter(|_| !keep) {
            d.samples_m.clear();
            d.samples_lockup_vehicles.clear();
        }
    }
    Ok(axum::Json(SpacingResponse {
        required_spacing_m: a.required_spacing_m,
        margin_m: a.margin_m,
        status: a.status,
        detail,
        caution_share: q.caution_share,
        mode: q.mode,
        confidence: a.sampled.then_some(q.confidence),
        follower_stopping_distance_m: a.follower_stopping_distance_m,
        leader_credit_m: a.leader_credit_m,
        stopped: a.verdict.stopped,
        wheel_lockup: a.verdict.wheel_lockup,
        lockup_vehicles: a.verdict.lockup_vehicles,
        collision_probability: a.collision_probability,
        follower,
        leader,
    }))
}

/// The two trains of a spacing question, prepared to run: a sampled train returns its samples
/// (the quantiles and the joint draws need them; they are dropped again unless it asked), and
/// the two are drawn independently.
struct Pair {
    follower: PredictRequest,
    leader: Option<PredictRequest>,
    /// Whether each train (follower, leader) asked for its samples.
    keep_samples: [bool; 2],
    /// The leader's seed was the follower's and was moved to seed + 1.
    reseeded: bool,
}

impl Pair {
    fn new(mut follower: PredictRequest, mut leader: Option<PredictRequest>) -> Self {
        let mut keep_samples = [false, false];
        let mut seeds = [None, None];
        for (i, r) in [Some(&mut follower), leader.as_mut()].into_iter().enumerate() {
            if let Some(u) = r.and_then(|r| r.uncertainty.as_mut()) {
                keep_samples[i] = u.return_samples.unwrap_or(false);
                u.return_samples = Some(true);
                seeds[i] = Some(u.seed.unwrap_or(DEFAULT_SEED));
            }
        }
        // Equal seeds would draw the same factors for both trains.
        let mut reseeded = false;
        if let ([Some(f), Some(l)], Some(u)) = (seeds, leader.as_mut().and_then(|r| r.uncertainty.as_mut())) {
            if f == l {
                u.seed = Some(l.wrapping_add(1));
                reseeded = true;
            }
        }
        Self { follower, leader, keep_samples, reseeded }
    }
}

/// Both predictions. Sampled trains run in the pool's sampled lane, one job at a time, so the
/// two run one after the other (side by side, the second would only wait for the first's
/// turn); single runs go side by side. A follower that failed ends the question: the leader is
/// not run (sampled), or its run is dropped and so cancelled (side by side).
async fn run_pair(
    state: &SharedState,
    follower: PredictRequest,
    leader: Option<PredictRequest>,
) -> Result<(PredictionResponse, Option<PredictionResponse>), ServiceError> {
    let sampled = follower.uncertainty.is_some() || leader.as_ref().is_some_and(|l| l.uncertainty.is_some());
    let follower = async { state.predict(follower, Placement::Admit).await.map_err(|e| e.within("follower")) };
    let leader = async {
        match leader {
            Some(l) => state.predict(l, Placement::Admit).await.map(Some).map_err(|e| e.within("leader")),
            None => Ok(None),
        }
    };
    if sampled {
        let f = follower.await?;
        Ok((f, leader.await?))
    } else {
        tokio::try_join!(follower, leader)
    }
}
