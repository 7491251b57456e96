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

/// Simulations are counted by the fidelity that ran them: a 100-car train's nominal run at
/// hybrid; its samples at rigid, with the nominal run at rigid that scales them to hybrid's
/// distance.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn simulations_are_counted_by_fidelity() {
    let app = spawn_app().await;
    let (_, before) = app.get_text("/metrics").await;
    let body = serde_json::json!({
        "consist": [{"preset": "locomotive_es44ac", "count": 2}, {"preset": "covered_hopper_loaded", "count": 100}],
        "initial_speed_kmh": 60, "adhesion": {"constant": 0.25},
        "braking": {"pneumatic": {"application": "full_service"}},
        "uncertainty": {"mass_relative_sd": 0.03, "samples": 10, "scheme": "plain"},
    });
    app.predict(&body).await;
    let (_, after) = app.get_text("/metrics").await;
    let moved = |fidelity: &str| {
        let name = format!("ptc_brake_simulations_total{{fidelity=\"{fidelity}\"}}");
        counter(&after, &name) - counter(&before, &name)
    };
    assert_eq!(moved("hybrid"), 1.0, "the nominal run: {after}");
    assert_eq!(moved("rigid"), 11.0, "the ten plain samples and their calibration run");
}
