//! `POST /predict` and the curl-friendly `GET /predict?...`.

use crate::api::request::{AdhesionSpec, BrakingSpec};
use crate::api::request::{ConsistEntry, ControlSpec, MotorSpec, Preset};
use crate::api::{PredictRequest, RequestError};
use crate::service::error::{Problem, ServiceError};
use crate::service::extract::{Json, Query};
use crate::service::state::{Placement, PredictionResponse, SharedState};
use axum::extract::State;
use serde::Deserialize;
use utoipa::{IntoParams, ToSchema};

/// Predicts the stopping distance of one braking run.
#[utoipa::path(
    post,
    path = "/predict",
    security((), ("bearer" = [])),
    tag = "predict",
    request_body = PredictRequest,
    responses(
        (status = 200, description = "The prediction", body = PredictionResponse),
        (status = 400, description = "Malformed JSON, wrong type or unknown field", body = Problem, content_type = "application/problem+json"),
        (status = 401, description = "Authentication is on (`auth.tokens`) and the request has no valid bearer token", body = Problem, content_type = "application/problem+json",
            headers(("WWW-Authenticate" = String, description = "`Bearer`"))),
        (status = 413, description = "Body larger than the configured limit", body = Problem, content_type = "application/problem+json"),
        (status = 422, description = "Well-formed but physically meaningless; `field` names the offending field", body = Problem, content_type = "application/problem+json"),
        (status = 500, description = "Internal error (details are logged)", body = Problem, content_type = "application/problem+json"),
        (status = 503, description = "Simulation pool full", body = Problem, content_type = "application/problem+json",
            headers(("Retry-After" = u64, description = "Seconds to wait before retrying"))),
        (status = 504, description = "Simulation exceeded its wall-time budget", body = Problem, content_type = "application/problem+json"),
    )
)]
pub async fn post_predict(
    State(state): State<SharedState>,
    Json(req): Json<PredictRequest>,
) -> Result<axum::Json<PredictionResponse>, ServiceError> {
    state.predict(req, Placement::Admit).await.map(axum::Json)
}

/// Wagon load for the query form.
#[derive(Clone, Copy, Debug, Deserialize, ToSchema)]
#[serde(rename_all = "snake_case")]
pub enum Load {
    /// `wagon_loaded`.
    Loaded,
    /// `wagon_empty`.
    Empty,
}

/// The common case as query parameters: SD90MAC locomotives at the front, then wagons.
#[derive(Clone, Debug, Deserialize, IntoParams)]
#[serde(deny_unknown_fields)]
#[into_params(parameter_in = Query)]
pub struct PredictQuery {
    /// SD90MAC locomotives at the front (default 1).
    #[param(minimum = 1, maximum = 10000)]
    pub locomotives: Option<u32>,
    /// Wagons behind them (default 0).
    #[param(minimum = 0, maximum = 10000)]
    pub wagons: Option<u32>,
    /// Wagon load (default loaded).
    #[param(inline)]
    pub load: Option<Load>,
    /// Initial speed (km/h), 1–250.
    #[param(minimum = 1, maximum = 250)]
    pub speed_kmh: f64,
    /// Constant adhesion μ, 0.01–1.
    #[param(minimum = 0.01, maximum = 1)]
    pub mu: f64,
    /// Motor type (default ac).
    #[param(inline)]
    pub motor: Option<MotorSpec>,
    /// Fixed brake notch 1–3; without it the request default control applies.
    #[param(minimum = 1, maximum = 3)]
    pub notch: Option<u8>,
}

impl PredictQuery {
    /// The equivalent PredictRequest.
    pub fn into_request(self) -> Result<PredictRequest, RequestError> {
        let locomotives = self.locomotives.unwrap_or(1);
        if locomotives == 0 {
            return Err(RequestError { field: "locomotives".into(), message: "must be at least 1, got 0".into() });
        }
        let mut consist = vec![ConsistEntry {
            preset: Some(Preset::LocomotiveSd90mac),
            count: Some(locomotives),
            ..Default::default()
        }];
        let wagons = self.wagons.unwrap_or(0);
        if wagons > 0 {
            let preset = match self.load.unwrap_or(Load::Loaded) {
                Load::Loaded => Preset::WagonLoaded,
                Load::Empty => Preset::WagonEmpty,
            };
            consist.push(ConsistEntry { preset: Some(preset), count: Some(wagons), ..Default::default() });
        }
        Ok(PredictRequest {
            consist,
            initial_speed_kmh: self.speed_kmh,
            adhesion: AdhesionSpec { constant: Some(self.mu), ..Default::default() },
            braking: Some(BrakingSpec {
                motor: self.motor,
                control: self.notch.map(|n| ControlSpec { notch: Some(n), ..Default::default() }),
                ..Default::default()
            }),
            ..Default::default()
        })
    }
}

/// Renames request fields to the query parameters they came from.
fn query_field(e: RequestError) -> RequestError {
    let field = match e.field.as_str() {
        "initial_speed_kmh" => "speed_kmh",
        "adhesion.constant" => "mu",
        "consist[0].count" => "locomotives",
        "consist[1].count" => "wagons",
        "braking.control.notch" => "notch",
        _ => return e,
    };
    RequestError { field: field.to_string(), message: e.message }
}

/// Predicts the common case from query parameters; the same Prediction as `POST /predict`.
#[utoipa::path(
    get,
    path = "/predict",
    security((), ("bearer" = [])),
    tag = "predict",
    params(PredictQuery),
    responses(
        (status = 200, description = "The prediction", body = PredictionResponse),
        (status = 400, description = "Missing, mistyped or unknown parameter", body = Problem, content_type = "application/problem+json"),
        (status = 401, description = "Authentication is on (`auth.tokens`) and the request has no valid bearer token", body = Problem, content_type = "application/problem+json",
            headers(("WWW-Authenticate" = String, description = "`Bearer`"))),
        (status = 422, description = "A parameter out of its bounds; `field` names it", body = Problem, content_type = "application/problem+json"),
        (status = 500, description = "Internal error (details are logged)", body = Problem, content_type = "application/problem+json"),
        (status = 503, description = "Simulation pool full", body = Problem, content_type = "application/problem+json",
            headers(("Retry-After" = u64, description = "Seconds to wait before retrying"))),
        (status = 504, description = "Simulation exceeded its wall-time budget", body = Problem, content_type = "application/problem+json"),
    )
)]
pub async fn get_predict(
    State(state): State<SharedState>,
    Query(q): Query<PredictQuery>,
) -> Result<axum::Json<PredictionResponse>, ServiceError> {
    let req = q.into_request().map_err(ServiceError::Invalid)?;
    match state.predict(req, Placement::Admit).await {
        Err(ServiceError::Invalid(e)) => Err(ServiceError::Invalid(query_field(e))),
        other => other.map(axum::Json),
    }
}
