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
    assert!(items[2]["problem"]["detail"].as_str().unwrap_or_default().contains("invalid type"));
    // Same numbers as alone; the duplicate shared one simulation.
    assert_eq!(app.simulations(), 2);
    let single = app.predict(&notch_request()).await;
    assert_eq!(single["cache"], "hit");
    assert_eq!(numbers(&items[0]["prediction"]), numbers(&single));
    assert_eq!(numbers(&items[4]["prediction"]), numbers(&single));
    assert_ne!(items[3]["prediction"]["stopping_distance_m"], single["stopping_distance_m"]);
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
