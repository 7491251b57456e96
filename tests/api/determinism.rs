//! The same request gives bit-identical numbers (all but `solver.wall_time_ms` and `cache`)
//! run after run, and on pools of one and two threads, also when simulations run concurrently.

use crate::helpers::{notch_request, numbers, spawn_app_with};
use serde_json::{json, Value};

fn requests() -> Vec<Value> {
    let mrac: Value =
        serde_json::from_str(include_str!("../../examples/requests/mrac-ac-four-cars.json")).expect("example parses");
    let mut traced = notch_request();
    traced["output"] = json!({"trace": true, "trace_interval_s": 0.5});
    traced["model"]["energy_audit"] = json!(true);
    let mut pid = mrac.clone();
    pid["braking"]["control"] = json!({"pid": {}});
    pid["track"] = json!({"gradient_permille": [[0, 0], [300, -8]]});
    vec![notch_request(), mrac, traced, pid]
}

/// The numbers of every request, serialized: JSON text of shortest round-trip floats, so equal
/// text means equal bits.
async fn run(threads: usize, concurrent: bool) -> Vec<String> {
    let app = spawn_app_with(|s| {
        s.pool.threads = threads;
        s.cache.enabled = false;
    })
    .await;
    let reqs = requests();
    let answers: Vec<Value> = if concurrent {
        let futs = reqs.iter().map(|r| app.predict(r));
        futures_join_all(futs).await
    } else {
        let mut v = Vec::new();
        for r in &reqs {
            v.push(app.predict(r).await);
        }
        v
    };
    assert_eq!(app.simulations(), reqs.len() as u64, "cache disabled: every answer simulated");
    for a in &answers {
        assert!(a["cache"].is_null(), "no cache status without a cache: {}", a["cache"]);
    }
    answers.iter().map(|a| numbers(a).to_string()).collect()
}

async fn futures_join_all<F: std::future::Future<Output = Value>>(futs: impl Iterator<Item = F>) -> Vec<Value> {
    let mut out = Vec::new();
    let handles: Vec<_> = futs.collect();
    // Poll them together: one join per pair keeps this without extra crates.
    let mut it = handles.into_iter();
    while let Some(a) = it.next() {
        match it.next() {
            Some(b) => {
                let (x, y) = tokio::join!(a, b);
                out.push(x);
                out.push(y);
            }
            None => out.push(a.await),
        }
    }
    out
}

#[tokio::test]
async fn bit_identical_across_runs_and_pool_sizes() {
    let first = run(1, false).await;
    let again = run(1, false).await;
    let two = run(2, false).await;
    let two_concurrent = run(2, true).await;
    for (i, a) in first.iter().enumerate() {
        assert_eq!(a, &again[i], "request {i}: second run on 1 thread differs");
        assert_eq!(a, &two[i], "request {i}: 2 threads differ from 1");
        assert_eq!(a, &two_concurrent[i], "request {i}: concurrent runs on 2 threads differ");
    }
    // The traced request really carries a trace, so its samples were compared too.
    let traced: Value = serde_json::from_str(&first[2]).expect("json");
    assert!(!traced["trace"].is_null(), "trace present");
}
