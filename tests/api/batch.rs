//! POST /predict/batch.

use crate::helpers::{notch_request, numbers, spawn_app, spawn_app_with};
use serde_json::json;

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn batch_answers_in_order_with_per_item_problems() {
    let app = spawn_app().await;
    let good = notch_request();
    let mut other = notch_request();
    other["initial_speed_kmh"] = json!(40);
    let mut bad = notch_request();
    bad["adhesion"] = json!({"constant": 2});
    let malformed = json!({"consist": "three wagons"});
    let a = app.post("/predict/batch", &json!([good, bad, malformed, other, good])).await;
    assert_eq!(a.status, 200, "{}", a.body);
    let items = a.body.as_array().expect("list");
    let statuses: Vec<u64> = items.iter().map(|i| i["status"].as_u64().unwrap_or(0)).collect();
    assert_eq!(statuses, [200, 422, 400, 200, 200]);
    for (i, item) in items.iter().enumerate() {
        assert_eq!(item["index"], i);
    }
    assert_eq!(items[1]["problem"]["field"], "adhesion.constant");
    assert_eq!(items[1]["problem"]["status"], 422);
    assert!(items[1]["problem"]["request_id"].is_string());
    // A malformed item names its field (relative to the item) in words, not serde's types.
    assert_eq!(items[2]["problem"]["field"], "consist");
    let detail = items[2]["problem"]["detail"].as_str().unwrap_or_default();
    assert!(detail.contains("must be an array") && !detail.contains("Vec"), "{detail}");
    // Same numbers as alone; the duplicate shared one simulation.
    assert_eq!(app.simulations(), 2);
    let single = app.predict(&notch_request()).await;
    assert_eq!(single["cache"], "hit");
    assert_eq!(numbers(&items[0]["prediction"]), numbers(&single));
    assert_eq!(numbers(&items[4]["prediction"]), numbers(&single));
    assert_ne!(items[3]["prediction"]["stopping_distance_m"], single["stopping_distance_m"]);
}

/// A duplicate key is decoded by the rule of `POST /predict` (a 400 naming it), not the last
/// value winning: one parser for both.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_duplicate_key_is_the_same_400_in_a_batch_item_as_alone() {
    let app = spawn_app().await;
    let text = notch_request().to_string();
    let duplicated = text.replacen('{', r#"{"initial_speed_kmh": 40, "#, 1);
    let alone = app.post_raw("/predict", duplicated.clone()).await;
    let p = alone.problem(400);
    assert!(p["detail"].as_str().unwrap_or_default().contains("duplicate"), "{p}");
    let batch = app.post_raw("/predict/batch", format!("[{text}, {duplicated}]")).await;
    assert_eq!(batch.status, 200, "{}", batch.body);
    let items = batch.body.as_array().expect("list");
    assert_eq!(items[0]["status"], 200);
    assert_eq!(items[1]["status"], 400, "{}", items[1]);
    assert_eq!(items[1]["problem"]["field"], p["field"]);
    assert_eq!(items[1]["problem"]["detail"], p["detail"], "the same words as alone");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn batch_limits() {
    let app = spawn_app_with(|s| s.limits.max_batch_items = 2).await;
    let a = app.post("/predict/batch", &json!([notch_request(), notch_request(), notch_request()])).await;
    let p = a.problem(422);
    assert_eq!(p["field"], "batch");
    assert!(p["detail"].as_str().unwrap_or_default().contains('2'));
    app.post("/predict/batch", &json!([])).await.problem(422);
    app.post("/predict/batch", &json!({"not": "a list"})).await.problem(400);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_batch_larger_than_the_pool_shares_its_places() {
    // One thread, no queue: the batch takes the single place and runs its items one by one.
    let app = spawn_app_with(|s| {
        s.pool.threads = 1;
        s.pool.queue = 0;
    })
    .await;
    let items: Vec<_> = (0..4)
        .map(|i| {
            let mut r = notch_request();
            r["initial_speed_kmh"] = json!(40 + i);
            r
        })
        .collect();
    let a = app.post("/predict/batch", &json!(items)).await;
    assert_eq!(a.status, 200, "{}", a.body);
    assert!(a.body.as_array().expect("list").iter().all(|i| i["status"] == 200), "{}", a.body);
    assert_eq!(app.simulations(), 4);
    assert_eq!(app.state.pool.admitted(), 0, "places returned");
}

/// The notch request at another speed (a different cache key).
fn at_speed(kmh: u32) -> serde_json::Value {
    let mut r = notch_request();
    r["initial_speed_kmh"] = json!(kmh);
    r
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn an_all_hits_batch_is_served_while_the_pool_is_full() {
    let app = spawn_app_with(|s| {
        s.pool.threads = 1;
        s.pool.queue = 0;
    })
    .await;
    app.predict(&at_speed(40)).await;
    app.predict(&at_speed(50)).await;
    let before = app.simulations();
    // Take the only place, as a running simulation would.
    let held = app.state.pool.try_admit().expect("the place is free");
    assert_eq!(app.state.pool.admitted(), app.state.pool.capacity());
    app.post("/predict", &at_speed(60)).await.problem(503);
    let a = app.post("/predict/batch", &json!([at_speed(40), at_speed(50), at_speed(40)])).await;
    assert_eq!(a.status, 200, "{}", a.body);
    for item in a.body.as_array().expect("list") {
        assert_eq!(item["status"], 200, "{item}");
        assert_eq!(item["prediction"]["cache"], "hit", "{item}");
    }
    assert_eq!(app.simulations(), before, "nothing simulated");
    assert_eq!(app.state.pool.admitted(), 1, "the batch took no place");
    drop(held);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_misses_of_a_batch_still_get_places() {
    // Two places, one held: the batch's hit takes none, its two misses share the free one.
    let app = spawn_app_with(|s| {
        s.pool.threads = 1;
        s.pool.queue = 1;
    })
    .await;
    app.predict(&at_speed(40)).await;
    let held = app.state.pool.try_admit().expect("a place is free");
    let before = app.simulations();
    let a = app.post("/predict/batch", &json!([at_speed(41), at_speed(40), at_speed(42), at_speed(41)])).await;
    assert_eq!(a.status, 200, "{}", a.body);
    let items = a.body.as_array().expect("list");
    assert!(items.iter().all(|i| i["status"] == 200), "{}", a.body);
    assert_eq!(items[1]["prediction"]["cache"], "hit");
    assert_eq!(items[2]["prediction"]["cache"], "miss");
    let dup = [&items[0], &items[3]].map(|i| i["prediction"]["cache"].as_str().unwrap_or_default().to_string());
    assert!(dup.contains(&"miss".to_string()) && dup.contains(&"hit".to_string()), "one ran, one joined: {dup:?}");
    assert_eq!(app.simulations(), before + 2, "two distinct misses, the duplicate shared one run");
    assert_eq!(app.state.pool.admitted(), 1, "the batch's place is returned");
    drop(held);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_full_pool_refuses_a_batch_s_misses_item_by_item_and_a_batch_of_misses_whole() {
    let app = spawn_app_with(|s| {
        s.pool.threads = 1;
        s.pool.queue = 0;
        s.pool.retry_after_s = 2;
    })
    .await;
    app.predict(&at_speed(40)).await;
    let held = app.state.pool.try_admit().expect("the place is free");
    let bad = json!({"consist": "three wagons"});
    let a = app.post("/predict/batch", &json!([at_speed(40), at_speed(45), bad])).await;
    assert_eq!(a.status, 200, "the hit is served: {}", a.body);
    let items = a.body.as_array().expect("list");
    let statuses: Vec<u64> = items.iter().map(|i| i["status"].as_u64().unwrap_or(0)).collect();
    assert_eq!(statuses, [200, 503, 400]);
    assert_eq!(items[1]["problem"]["type"], "/problems/overloaded");
    assert_eq!(items[1]["problem"]["retry_after_s"], 2);
    assert_eq!(items[1]["problem"]["instance"], "/predict/batch#/1");
    // Nothing could be answered: the batch is refused as a whole, as a single request would be.
    let a = app.post("/predict/batch", &json!([at_speed(45), at_speed(46)])).await;
    let p = a.problem(503);
    assert_eq!(a.headers["retry-after"], "2");
    assert_eq!(p["retry_after_s"], 2);
    drop(held);
    let a = app.post("/predict/batch", &json!([at_speed(45), at_speed(46)])).await;
    assert_eq!(a.status, 200, "{}", a.body);
    assert_eq!(app.state.pool.admitted(), 0);
}
