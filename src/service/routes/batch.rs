//! `POST /predict/batch`: a list of PredictRequests, answered in order, computed in parallel.

use crate::api::{decode, PredictRequest, RequestError};
use crate::service::error::{Problem, ServiceError};
use crate::service::extract::Json;
use crate::service::state::{Placement, PredictionResponse, Prepared, SharedState};
use axum::extract::State;
use axum::http::HeaderMap;
use serde::{Deserialize, Serialize};
use std::collections::HashSet;
use std::sync::Arc;
use tokio::sync::Semaphore;
use utoipa::ToSchema;

/// One item's outcome: a prediction, or a problem of its own.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, ToSchema)]
pub struct BatchItem {
    /// Position in the request list, from 0.
    pub index: usize,
    /// The status this item would have had alone (200, 400, 422, 500, 503, 504); 503 when
    /// the pool was full and the item was not in the cache.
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

/// Predicts each request of a list. Items the cache already holds are answered first and take
/// no pool place. The misses then take as many places as they have distinct requests (at most
/// the pool's capacity, at least one) in one step, and share them; if not one place is free,
/// each miss is answered as it would be alone (from an identical simulation in flight, or a 503
/// item with `retry_after_s`). The whole batch answers 503 only when it got no prediction at all
/// because the pool was full.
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
        (status = 408, description = "The body did not arrive within `server.body_timeout_s`", body = Problem, content_type = "application/problem+json"),
        (status = 415, description = "The body is not declared as JSON (`content-type: application/json`)", body = Problem, content_type = "application/problem+json"),
        (status = 422, description = "Empty list or more items than configured", body = Problem, content_type = "application/problem+json"),
        (status = 500, description = "Internal error (details are logged)", body = Problem, content_type = "application/problem+json"),
        (status = 503, description = "Simulation pool full and no item answered from the cache", body = Problem, content_type = "application/problem+json",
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
    let problem = |index: usize, e: &ServiceError| item_problem(index, request_id.as_deref(), e);
    let mut out: Vec<Option<BatchItem>> = vec![None; items.len()];
    // Parse and validate every item, and answer what the cache already holds.
    let mut misses: Vec<(usize, Prepared)> = Vec::new();
    for (index, v) in items.into_iter().enumerate() {
        // An item's field paths are relative to the item (its instance says which one).
        let prepared = decode::json_value::<PredictRequest>(v)
            .map_err(ServiceError::BadRequest)
            .and_then(|req| state.prepare(req));
        match prepared {
            Err(e) => out[index] = Some(problem(index, &e)),
            Ok(p) => match state.cached(&p).await {
                Some(hit) => out[index] = Some(BatchItem { index, status: 200, prediction: Some(hit), problem: None }),
                None => misses.push((index, p)),
            },
        }
    }
    let mut shed = None;
    if !misses.is_empty() {
        // Identical misses share one simulation, so one place serves them all; an uncertain
        // item takes a place of the sampled lane when it runs, not one of these.
        let mut seen = HashSet::new();
        let singles = misses.iter().filter(|(_, p)| p.work() == 1 && seen.insert(p.key())).count();
        let reservation = match (singles > 0).then(|| state.pool.try_admit_up_to(singles)).transpose() {
            Ok(None) => None,
            Ok(Some(admission)) => {
                let places = Arc::new(Semaphore::new(admission.places()));
                Some((Arc::new(admission), places))
            }
            Err(e) => {
                shed = Some(e);
                None
            }
        };
        let mut tasks = tokio::task::JoinSet::new();
        for (index, p) in misses {
            let state = state.clone();
            let reservation = reservation.clone();
            tasks.spawn(async move {
                let r = match reservation {
                    Some((admission, places)) => {
                        let r = state.run(p, Placement::Reserved { places }).await;
                        drop(admission);
                        r
                    }
                    // No place at all: as if alone (joins an identical run in flight, or 503).
                    None => state.run(p, Placement::Admit).await,
                };
                (index, r)
            });
        }
        while let Some(joined) = tasks.join_next().await {
            let (index, r) = joined.map_err(|e| ServiceError::Internal(format!("batch task: {e}")))?;
            out[index] = Some(match r {
                Ok(p) => BatchItem { index, status: 200, prediction: Some(p), problem: None },
                Err(e) => problem(index, &e),
            });
        }
    }
    let out = out
        .into_iter()
        .enumerate()
        .map(|(i, o)| o.ok_or_else(|| ServiceError::Internal(format!("batch item {i} has no result"))))
        .collect::<Result<Vec<_>, _>>()?;
    match shed {
        // Shed and nothing predicted: the batch as a whole is refused, with Retry-After.
        // (Its shed items are already counted in `ptc_brake_shed_total`.)
        Some(e) if out.iter().all(|i| i.prediction.is_none()) => Err(e),
        _ => Ok(axum::Json(out)),
    }
}
