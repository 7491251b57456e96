//! /healthz, /readyz, /metrics.

use crate::helpers::{notch_request, spawn_app};

fn counter(text: &str, prefix: &str) -> f64 {
    text.lines().filter(|l| l.starts_with(prefix)).filter_map(|l| l.rsplit(' ').next()?.parse::<f64>().ok()).sum()
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn health_and_readiness() {
    let app = spawn_app().await;
    let a = app.get("/healthz").await;
    assert_eq!(a.status, 200);
    assert_eq!(a.body["status"], "ok");
    let a = app.get("/readyz").await;
    assert_eq!(a.status, 200);
    assert_eq!(a.body["ready"], true);
    assert_eq!(a.body["capacity"].as_u64(), Some(app.state.pool.capacity() as u64));
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn metrics_move() {
    let app = spawn_app().await;
    let route = "ptc_brake_http_requests_total{route=\"/predict\",method=\"POST\",status=\"200\"}";
    let (_, before) = app.get_text("/metrics").await;
    app.predict(&notch_request()).await;
    app.predict(&notch_request()).await;
    let (status, after) = app.get_text("/metrics").await;
    assert_eq!(status, 200);
    assert!(counter(&after, route) >= counter(&before, route) + 2.0, "{after}");
    assert!(counter(&after, "ptc_brake_cache_hits_total") >= counter(&before, "ptc_brake_cache_hits_total") + 1.0);
    assert!(counter(&after, "ptc_brake_cache_misses_total") >= counter(&before, "ptc_brake_cache_misses_total") + 1.0);
    assert!(counter(&after, "ptc_brake_simulations_total") >= counter(&before, "ptc_brake_simulations_total") + 1.0);
    for name in [
        "ptc_brake_http_request_duration_seconds_bucket",
        "ptc_brake_simulation_duration_seconds_bucket",
        "ptc_brake_pool_busy_slots",
        "ptc_brake_pool_queue_depth",
        "ptc_brake_cache_entries",
    ] {
        assert!(after.contains(name), "{name} missing");
    }
}
