//! `GET /metrics`: Prometheus text exposition.

use crate::service::state::SharedState;
use crate::service::telemetry::{metrics_handle, names};
use axum::extract::State;
use axum::http::header::CONTENT_TYPE;
use axum::response::IntoResponse;

/// Request counts and latencies by route and status, cache hits, misses and evictions, pool
/// busy slots and queue depth, simulation time.
#[utoipa::path(
    get,
    path = "/metrics",
    tag = "operations",
    responses((status = 200, description = "Prometheus text format", body = String, content_type = "text/plain"))
)]
pub async fn metrics(State(state): State<SharedState>) -> impl IntoResponse {
    metrics::gauge!(names::POOL_BUSY).set(state.pool.busy() as f64);
    metrics::gauge!(names::POOL_QUEUE_DEPTH).set(state.pool.queue_depth() as f64);
    metrics::gauge!(names::POOL_THREADS).set(state.pool.threads() as f64);
    metrics::gauge!(names::POOL_CAPACITY).set(state.pool.capacity() as f64);
    metrics::gauge!(names::CACHE_ENTRIES).set(state.cache.entries().await as f64);
    let body = match metrics_handle() {
        Some(h) => {
            h.run_upkeep();
            h.render()
        }
        None => String::new(),
    };
    ([(CONTENT_TYPE, "text/plain; version=0.0.4; charset=utf-8")], body)
}
