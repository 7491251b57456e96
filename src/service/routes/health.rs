//! `GET /healthz` (liveness) and `GET /readyz` (readiness: not draining; the pool's load and
//! the shared cache's state as details).

use crate::service::cache::{SharedCacheIntegrity, SharedCacheState};
use crate::service::error::{Problem, ServiceError};
use crate::service::state::SharedState;
use axum::extract::State;
use serde::{Deserialize, Serialize};
use std::sync::atomic::Ordering;
use utoipa::ToSchema;

/// Health answer.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, ToSchema)]
pub struct Health {
    /// `ok`.
    pub status: String,
    /// Model and numerics version.
    pub model_version: String,
}

/// Readiness answer.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, ToSchema)]
pub struct Readiness {
    /// Always true in a 200 answer.
    pub ready: bool,
    /// Simulation jobs running (both lanes).
    pub busy_slots: usize,
    /// Admitted jobs waiting for a worker (both lanes).
    pub queue_depth: usize,
    /// Places of the single-simulation lane: worker threads plus queue places.
    pub capacity: usize,
    /// Places of the sampled lane (requests with `uncertainty`, enforcement): the job running
    /// and those that can still finish in turn within the request timeout.
    pub sampled_capacity: usize,
    /// The Redis cache shared by replicas (`cache.redis_url`): `off` (not configured), `up`
    /// (answered a PING just now) or `down` (did not, within `cache.redis_timeout_ms`). A
    /// replica whose Redis is down still serves, from its own cache and simulations, so it
    /// stays ready.
    pub shared_cache: SharedCacheState,
    /// How entries read from the shared cache are checked: `off` (no shared cache), `hmac`
    /// (authenticated under `cache.redis_hmac_key`) or `trusted` (no key: checked against the
    /// question and model version only, so Redis and whoever can write to it are trusted).
    pub shared_cache_integrity: SharedCacheIntegrity,
}

/// Liveness: the process answers.
#[utoipa::path(get, path = "/healthz", tag = "operations", responses((status = 200, description = "Alive", body = Health)))]
pub async fn healthz() -> axum::Json<Health> {
    axum::Json(Health { status: "ok".into(), model_version: crate::engine::MODEL_VERSION.into() })
}

/// Readiness: 503 only while draining for shutdown. A busy pool stays ready: its load is in
/// the answer, and a request that finds its lane full answers 503 at once on its own.
#[utoipa::path(
    get,
    path = "/readyz",
    tag = "operations",
    responses(
        (status = 200, description = "Ready for traffic", body = Readiness),
        (status = 503, description = "Draining for shutdown", body = Problem, content_type = "application/problem+json"),
    )
)]
pub async fn readyz(State(state): State<SharedState>) -> Result<axum::Json<Readiness>, ServiceError> {
    if state.draining.load(Ordering::SeqCst) {
        return Err(ServiceError::NotReady("draining for shutdown".into()));
    }
    Ok(axum::Json(Readiness {
        ready: state.ready(),
        busy_slots: state.pool.busy(),
        queue_depth: state.pool.queue_depth(),
        capacity: state.pool.capacity(),
        sampled_capacity: state.pool.sampled_capacity(),
        shared_cache: state.cache.shared_state(true).await,
        shared_cache_integrity: state.cache.shared_integrity(),
    }))
}
