//! Admission control (503 with Retry-After) and the simulation budget (504).

use crate::helpers::{notch_request, slow_request, spawn_app_with};

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_full_pool_answers_503_with_retry_after_at_once() {
    let app = spawn_app_with(|s| {
        s.pool.threads = 1;
        s.pool.queue = 0;
        s.pool.retry_after_s = 3;
    })
    .await;
    let (client, url) = (app.client.clone(), app.url("/predict"));
    let slow =
        tokio::spawn(async move { client.post(url).json(&slow_request(300)).send().await.expect("POST").status() });
    app.wait_busy(1).await;
    let t0 = std::time::Instant::now();
    let a = app.post("/predict", &notch_request()).await;
    let p = a.problem(503);
    assert!(t0.elapsed().as_secs_f64() < 1.0, "refused at once, not queued");
    assert_eq!(a.headers["retry-after"], "3");
    assert!(p["detail"].as_str().unwrap_or_default().contains("slot"));
    // A full pool is load, not unreadiness: /readyz stays 200 and shows it.
    let r = app.get("/readyz").await;
    assert_eq!(r.status, 200, "{}", r.body);
    assert_eq!((r.body["ready"].as_bool(), r.body["busy_slots"].as_u64()), (Some(true), Some(1)), "{}", r.body);
    assert_eq!(app.get("/healthz").await.status, 200);
    assert_eq!(slow.await.expect("task"), 200);
    assert_eq!(app.state.pool.admitted(), 0);
    assert_eq!(app.get("/readyz").await.status, 200);
    assert_eq!(app.post("/predict", &notch_request()).await.status, 200, "the slot is free again");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn an_exhausted_budget_answers_504_and_frees_the_slot() {
    let app = spawn_app_with(|s| {
        s.pool.threads = 1;
        s.pool.queue = 0;
        s.pool.simulation_budget_ms = 1;
    })
    .await;
    let a = app.post("/predict", &slow_request(100)).await;
    let p = a.problem(504);
    assert!(p["detail"].as_str().unwrap_or_default().contains("budget"), "{p}");
    assert_eq!(app.state.pool.admitted(), 0, "slot freed");
    assert_eq!(app.state.pool.busy(), 0);
    assert_eq!(app.get("/readyz").await.status, 200);
    // The next request is admitted (and runs into the same tiny budget), not shed.
    let mut other = slow_request(100);
    other["initial_speed_kmh"] = serde_json::json!(60);
    app.post("/predict", &other).await.problem(504);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_request_timeout_answers_504_problem() {
    let app = spawn_app_with(|s| s.server.request_timeout_s = 0.05).await;
    let a = app.post("/predict", &slow_request(300)).await;
    let p = a.problem(504);
    assert_eq!(p["type"], "/problems/request-timeout");
}
