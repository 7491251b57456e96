//! `POST /predict/batch`: a list of PredictRequests, answered in order, computed in parallel.

use crate::api::{PredictRequest, RequestError};
use crate::service::batch;
pub use crate::service::batch::BatchItem;
use crate::service::error::responses::{BodyProblems, CommonProblems};
use crate::service::error::{Problem, ServiceError};
use crate::service::extract::Json;
use crate::service::state::SharedState;
use axum::extract::State;
use axum::http::HeaderMap;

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
        (status = 422, description = "Empty list or more items than configured", body = Problem, content_type = "application/problem+json"),
        (status = 503, description = "Simulation pool full and no item answered from the cache, or answers wait for their readers beyond `server.max_held_response_bytes`", body = Problem, content_type = "application/problem+json",
            headers(("Retry-After" = u64, description = "Seconds to wait before retrying"))),
        CommonProblems, BodyProblems,
    )
)]
pub async fn post_batch(
    State(state): State<SharedState>,
    headers: HeaderMap,
    Json(items): Json<Vec<Box<serde_json::value::RawValue>>>,
) -> Result<axum::Json<Vec<BatchItem>>, ServiceError> {
    let max = state.settings.limits.max_batch_items;
    if items.is_empty() || items.len() > max {
        return Err(ServiceError::Invalid(RequestError {
            field: "batch".into(),
            message: format!("must list between 1 and {max} requests, got {}", items.len()),
        }));
    }
    let request_id = headers.get("x-request-id").and_then(|v| v.to_str().ok());
    batch::predict_all(&state, items, request_id).await.map(axum::Json)
}
