//! A batch of predictions: every item parsed and validated on its own, the cache's answers
//! first, the misses sharing the pool places the batch could get in one step.

use crate::api::{decode, PredictRequest};
use crate::service::error::{Problem, ServiceError};
use crate::service::state::{Placement, PredictionResponse, Prepared, SharedState};
use serde::{Deserialize, Serialize};
use serde_json::value::RawValue;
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

/// Every item's outcome, in order. The batch as a whole fails only when the pool was full and
/// not one item got a prediction (the first 503, with its `Retry-After`), or on a defect.
/// Items arrive as their raw text and are decoded one by one exactly as a `POST /predict` body
/// is (`decode::json`): a duplicate key, say, is a 400 for the item, not a last value that wins.
pub async fn predict_all(
    state: &SharedState,
    items: Vec<Box<RawValue>>,
    request_id: Option<&str>,
) -> Result<Vec<BatchItem>, ServiceError> {
    let problem = |index: usize, e: &ServiceError| item_problem(index, request_id, e);
    let mut out: Vec<Option<BatchItem>> = vec![None; items.len()];
    // Parse and validate every item, and answer what the cache already holds.
    let mut misses: Vec<(usize, Prepared)> = Vec::new();
    for (index, v) in items.into_iter().enumerate() {
        // An item's field paths are relative to the item (its instance says which one).
        let prepared = decode::json::<PredictRequest>(v.get().as_bytes())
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
        _ => Ok(out),
    }
}
