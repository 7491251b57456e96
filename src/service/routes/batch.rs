//! `POST /predict/batch`: a list of PredictRequests, answered in order, computed in parallel.

use crate::api::{PredictRequest, RequestError};
use crate::service::error::{Problem, ServiceError};
use crate::service::extract::Json;
use crate::service::state::{Placement, PredictionResponse, SharedState};
use axum::extract::State;
use axum::http::HeaderMap;
use serde::{Deserialize, Serialize};
use std::sync::Arc;
use tokio::sync::Semaphore;
use utoipa::ToSchema;

/// One item's outcome: a prediction, or a problem of its own.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, ToSchema)]
pub struct BatchItem {
    /// Position in the request list, from 0.
    pub index: usize,
    /// The status this item would have had alone (200, 400, 422, 500, 503, 504).
    pub status: u16,
    /// The prediction, when `status` is 200.
    #[serde(skip_serializing_if = "Option::is_none", default)]
    pub prediction: Option<PredictionResponse>,
    /// The problem, otherwise.
    #[serde(skip_serializing_if = "Option::is_none", default)]
    pub problem: Option<Problem>,
}

fn item_problem(index: usize, request_id: Option<&str>, e: &ServiceError) -> BatchItem {
    let p = Problem {
        instance: Some(format!("/predict/batch#/{index}")),
        request_id: request_id.map(str::to_string),
        ..e.problem()
    };
    BatchItem { index, status: p.status, prediction: None, problem: Some(p) }
}

/// Predicts each request of a list. The batch takes as many pool places as it has valid items
/// (at most the pool's capacity, at least one) at once, or answers 503; its items then share
/// those places, and cache hits take none.
#[utoipa::path(
    post,
    path = "/predict/batch",
    security((), ("bearer" = [])),
    tag = "predict",
    request_body(content = Vec<PredictRequest>, description = "1 to `limits.max_batch_items` requests"),
    responses(
        (status = 200, description = "One result per request, in order; failed items carry a problem", body = Vec<BatchItem>),
        (status = 400, description = "The body is not a JSON array", body = Problem, content_type = "application/problem+json"),
        (status = 401, description = "Authentication is on (`auth.tokens`) and the request has no valid bearer token", body = Problem, content_type = "application/problem+json",
            headers(("WWW-Authenticate" = String, description = "`Bearer`"))),
        (status = 413, description = "Body larger than the configured limit", body = Problem, content_type = "application/problem+json"),
        (status = 422, description = "Empty list or more items than configured", body = Problem, content_type = "application/problem+json"),
        (status = 500, description = "Internal error (details are logged)", body = Problem, content_type = "application/problem+json"),
        (status = 503, description = "Simulation pool full", body = Problem, content_type = "application/problem+json",
            headers(("Retry-After" = u64, description = "Seconds to wait before retrying"))),
    )
)]
pub async fn post_batch(
    State(state): State<SharedState>,
    headers: HeaderMap,
    Json(items): Json<Vec<serde_json::Value>>,
) -> Result<axum::Json<Vec<BatchItem>>, ServiceError> {
    let max = state.settings.limits.max_batch_items;
    if items.is_empty() || items.len() > max {
        return Err(ServiceError::Invalid(RequestError {
            field: "batch".into(),
            message: format!("must list between 1 and {max} requests, got {}", items.len()),
        }));
    }
    let request_id = headers.get("x-request-id").and_then(|v| v.to_str().ok()).map(str::to_string);
    let parsed: Vec<Result<PredictRequest, ServiceError>> = items
        .into_iter()
        .map(|v| serde_json::from_value(v).map_err(|e| ServiceError::BadRequest(format!("JSON body: {e}"))))
        .collect();
    let valid = parsed.iter().filter(|r| r.is_ok()).count();
    let mut out: Vec<Option<BatchItem>> = vec![None; parsed.len()];
    let mut tasks = tokio::task::JoinSet::new();
    if valid > 0 {
        let admission = Arc::new(state.pool.try_admit_up_to(valid)?);
        let places = Arc::new(Semaphore::new(admission.places()));
        for (index, r) in parsed.into_iter().enumerate() {
            match r {
                Ok(req) => {
                    let (state, places, admission) = (state.clone(), places.clone(), admission.clone());
                    tasks.spawn(async move {
                        let r = state.predict(req, Placement::Reserved(places)).await;
                        drop(admission);
                        (index, r)
                    });
                }
                Err(e) => out[index] = Some(item_problem(index, request_id.as_deref(), &e)),
            }
        }
    } else {
        for (index, r) in parsed.into_iter().enumerate() {
            if let Err(e) = r {
                out[index] = Some(item_problem(index, request_id.as_deref(), &e));
            }
        }
    }
    while let Some(joined) = tasks.join_next().await {
        let (index, r) = joined.map_err(|e| ServiceError::Internal(format!("batch task: {e}")))?;
        out[index] = Some(match r {
            Ok(p) => BatchItem { index, status: 200, prediction: Some(p), problem: None },
            Err(e) => item_problem(index, request_id.as_deref(), &e),
        });
    }
    out.into_iter()
        .enumerate()
        .map(|(i, o)| o.ok_or_else(|| ServiceError::Internal(format!("batch item {i} has no result"))))
        .collect::<Result<Vec<_>, _>>()
        .map(axum::Json)
}
