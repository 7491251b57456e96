//! `POST /enforcement`: how far the train may still run before the penalty brake must be
//! requested to meet a target, and the braking curve to it (ptc.md). The arithmetic is the
//! engine's (`engine::ptc::enforcement`); this is the HTTP shell.

use crate::api::error::{err, num};
use crate::api::request::Limits;
use crate::api::{bounds, PredictRequest, RequestError};
use crate::engine::ptc::enforcement::{self, Answer, Question};
use crate::engine::units::{kmh_to_mps, mps_to_kmh};
use crate::engine::Scenario;
use crate::service::error::responses::{BodyProblems, CommonProblems, PoolProblems};
use crate::service::error::{Problem, ServiceError};
use crate::service::extract::Json;
use crate::service::pool::Lane;
use crate::service::state::SharedState;
use serde::{Deserialize, Serialize};
use utoipa::ToSchema;

/// Default reaction time (s).
pub const DEFAULT_REACTION_TIME_S: f64 = 2.0;
/// Default warning time (s).
pub const DEFAULT_WARNING_TIME_S: f64 = 10.0;
pub use crate::engine::ptc::DEFAULT_CONFIDENCE;
/// Default speed step of the braking curve (km/h).
pub const DEFAULT_CURVE_STEP_KMH: f64 = 5.0;

/// Where and how slow the train must be.
#[derive(Clone, Debug, Deserialize, Serialize, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct TargetSpec {
    /// Target position ahead of the train's front now (m), greater than 0.
    pub distance_m: f64,
    /// Speed to be at or below at the target (km/h), at most the current speed; 0: stop there.
    pub speed_kmh: f64,
}

/// A train at its current speed (`train.initial_speed_kmh`), a target, and the times and
/// confidence of the enforcement.
#[derive(Clone, Debug, Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct EnforcementRequest {
    /// The train; with `uncertainty`, the braking distances are taken at `confidence`.
    pub train: PredictRequest,
    /// The target.
    pub target: TargetSpec,
    /// Time from the enforcement decision to the brake request, run at the current speed (s).
    /// Default 2.
    pub reaction_time_s: Option<f64>,
    /// Warning given this long before enforcement, at the current speed (s). Default 10.
    pub warning_time_s: Option<f64>,
    /// Confidence of the braking distances (-), in (0, 1); read only with `train.uncertainty`.
    /// Default 0.95.
    pub confidence: Option<f64>,
    /// Speed step of the braking curve (km/h). Default 5.
    pub curve_step_kmh: Option<f64>,
}

/// The enforcement answer.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, ToSchema)]
pub struct EnforcementResponse {
    /// Braking start, distances, verdict, the runs behind them, and the braking curve.
    #[serde(flatten)]
    pub answer: Answer,
    /// Current speed (km/h).
    pub speed_kmh: f64,
    /// The confidence of the distances, or null when the train has no uncertainty (nominal;
    /// `notes` says so).
    pub confidence: Option<f64>,
    /// The verdict in words, with what it rests on.
    pub detail: String,
}

impl EnforcementRequest {
    /// The train and the question, every number checked against its bound (`train.` fields
    /// prefixed), the target within the gradient profile.
    pub fn into_question(self, limits: &Limits) -> Result<(Scenario, Question), RequestError> {
        let scenario = self.train.into_scenario_with(limits).map_err(|e| e.within("train"))?;
        let target_distance_m = bounds::TARGET_DISTANCE_M.check("target.distance_m", self.target.distance_m)?;
        let target_speed_kmh = bounds::TARGET_SPEED_KMH.check("target.speed_kmh", self.target.speed_kmh)?;
        let speed_kmh = mps_to_kmh(scenario.initial_speed_mps);
        if target_speed_kmh > speed_kmh {
            return Err(err(
                "target.speed_kmh",
                format!("must be at most the current speed {} km/h, got {}", num(speed_kmh), num(target_speed_kmh)),
            ));
        }
        let time = |name: &str, v: Option<f64>, d: f64| bounds::ENFORCEMENT_TIME_S.check(name, v.unwrap_or(d));
        let q = Question {
            target_distance_m,
            target_speed_mps: kmh_to_mps(target_speed_kmh),
            reaction_time_s: time("reaction_time_s", self.reaction_time_s, DEFAULT_REACTION_TIME_S)?,
            warning_time_s: time("warning_time_s", self.warning_time_s, DEFAULT_WARNING_TIME_S)?,
            confidence: bounds::CONFIDENCE.check("confidence", self.confidence.unwrap_or(DEFAULT_CONFIDENCE))?,
            curve_step_mps: kmh_to_mps(
                bounds::CURVE_STEP_KMH
                    .check("curve_step_kmh", self.curve_step_kmh.unwrap_or(DEFAULT_CURVE_STEP_KMH))?,
            ),
        };
        // The braking runs cover the track up to the target: a profile that ends before it
        // would be extrapolated there without a word.
        if let Some(&(last_m, _)) = scenario.track.gradient_permille.last() {
            if last_m < target_distance_m {
                return Err(err(
                    "train.track.gradient_permille",
                    format!(
                        "must reach the target at {} m (its last row is at {} m)",
                        num(target_distance_m),
                        num(last_m)
                    ),
                ));
            }
        }
        Ok((scenario, q))
    }
}

/// Where braking must start to meet a target at a confidence, the enforcement and warning
/// points before it, the verdict with the runs it rests on (a slide or a train that did not
/// stop is never `clear`), and the braking curve. Not cached; its braking runs (four per curve
/// point and for the braking start, and with uncertainty three screened quantiles of its
/// samples) take one place of the pool's sampled lane.
#[utoipa::path(
    post,
    path = "/enforcement",
    security((), ("bearer" = [])),
    tag = "ptc",
    request_body = EnforcementRequest,
    responses(
        (status = 200, description = "Distances, verdict and braking curve", body = EnforcementResponse),
        (status = 400, description = "Malformed JSON, wrong type, missing or unknown field; `field` names it", body = Problem, content_type = "application/problem+json"),
        (status = 422, description = "Out of bounds, a target behind the train, a target speed above the current speed, or a gradient profile that ends before the target; `field` names it (`train.` prefixed for the train)", body = Problem, content_type = "application/problem+json"),
        CommonProblems, BodyProblems, PoolProblems,
    )
)]
pub async fn post_enforcement(
    axum::extract::State(state): axum::extract::State<SharedState>,
    Json(req): Json<EnforcementRequest>,
) -> Result<axum::Json<EnforcementResponse>, ServiceError> {
    let (scenario, q) = req.into_question(&state.limits)?;
    let samples = scenario.uncertainty.as_ref().map(|u| u.samples);
    let speed_kmh = mps_to_kmh(scenario.initial_speed_mps);
    // Its braking runs go through parallel iterators: the sampled lane, whatever their number.
    let lane = Lane::Sampled;
    let admission = state.pool.try_admit_lane(lane)?;
    let confidence = samples.map(|_| q.confidence);
    let answer =
        state.pool.run_job(lane, move |budget| enforcement::assess(&scenario, &q, budget), admission).await.map_err(
            |e| match (e, samples) {
                (ServiceError::SimulationBudget(d), Some(n)) => {
                    ServiceError::SimulationBudget(format!("{d}; each quantile at the confidence draws {n} samples"))
                }
                (e, _) => e,
            },
        )?;
    Ok(axum::Json(EnforcementResponse { speed_kmh, confidence, detail: answer.detail(), answer }))
}
