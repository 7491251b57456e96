//! Work nobody waits for is cancelled: a client that disconnects, or a request that answers
//! 504 at the request timeout, frees its pool place within a second (the simulations stop at
//! their next solver step), in both lanes of the pool.

use crate::helpers::{slow_request, spawn_app_with, TestApp};
use serde_json::{json, Value};
use std::time::{Duration, Instant};

/// Runs for far longer than the test waits: 300 wagons at full fidelity take about a second
/// each, so 40 plain samples of them hold the sampled lane until their 20 s budget.
fn long_sampled() -> Value {
    let mut r = slow_request(300);
    r["uncertainty"] = json!({"scheme": "plain", "samples": 40, "adhesion_relative_sd": 0.1, "seed": 3});
    r
}

/// One simulation of the same kind that runs until its budget: the explicit reference
/// integrator (steps of at most 1 ms) on 300 wagons.
fn long_single() -> Value {
    let mut r = slow_request(300);
    r["model"]["solver"] = json!("explicit_reference");
    r
}

/// How long after `since` the pool had nothing running and no place taken (panics past 5 s).
async fn idle_after(app: &TestApp, since: Instant) -> Duration {
    loop {
        if app.state.pool.busy() == 0 && app.state.pool.admitted() == 0 {
            return since.elapsed();
        }
        assert!(since.elapsed() < Duration::from_secs(5), "the pool is still working 5 s later");
        tokio::time::sleep(Duration::from_millis(5)).await;
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_client_that_goes_away_frees_the_pool_within_a_second() {
    let app = spawn_app_with(|s| {
        s.pool.threads = 1;
        s.pool.queue = 1;
    })
    .await;
    for body in [long_single(), long_sampled()] {
        let (client, url) = (app.client.clone(), app.url("/predict"));
        let request = tokio::spawn(async move { client.post(url).json(&body).send().await.map(|r| r.status()) });
        app.wait_busy(1).await;
        tokio::time::sleep(Duration::from_millis(300)).await;
        assert_eq!(app.state.pool.busy(), 1, "still running 0.3 s in");
        // Dropping the task drops its connection: the client has gone away.
        request.abort();
        let gone = Instant::now();
        let idle = idle_after(&app, gone).await;
        eprintln!("pool idle {:.0} ms after the client went away", idle.as_secs_f64() * 1e3);
        assert!(idle < Duration::from_secs(1), "idle only {idle:?} after the disconnect");
    }
    // And the pool serves again.
    let a = app.post("/predict", &slow_request(3)).await;
    assert_eq!(a.status, 200, "{}", a.body);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_request_timeout_cancels_its_work_and_the_queued_work_behind_it() {
    let app = spawn_app_with(|s| {
        s.pool.threads = 1;
        s.pool.queue = 1;
        s.server.request_timeout_s = 1.0;
    })
    .await;
    let app = std::sync::Arc::new(app);
    // One running and one queued behind it in the single lane, one in the sampled lane: all
    // three answer 504 at the timeout, and none of them works on afterwards.
    let mut queued = long_single();
    queued["initial_speed_kmh"] = json!(60);
    let mut tasks = Vec::new();
    for body in [long_single(), queued, long_sampled()] {
        let app = app.clone();
        tasks.push(tokio::spawn(async move { app.post("/predict", &body).await }));
        tokio::time::sleep(Duration::from_millis(50)).await;
    }
    let mut last = Instant::now();
    for t in tasks {
        let a = t.await.expect("joins");
        last = Instant::now();
        assert_eq!(a.problem(504)["type"], "/problems/request-timeout");
    }
    let idle = idle_after(&app, last).await;
    eprintln!("pool idle {:.0} ms after the last 504", idle.as_secs_f64() * 1e3);
    assert!(idle < Duration::from_secs(1), "idle only {idle:?} after the last 504");
    let (_, metrics) = app.get_text("/metrics").await;
    assert!(metrics.contains("ptc_brake_pool_cancelled_total"), "cancellations are counted");
}
