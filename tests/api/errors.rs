//! Bad inputs: their status, and a problem body naming the field.

use crate::helpers::{notch_request, spawn_app, spawn_app_with};
use serde_json::json;

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn malformed_json_is_400_problem() {
    let app = spawn_app().await;
    let a = app.post_raw("/predict", "{\"consist\": [").await;
    let p = a.problem(400);
    assert_eq!(p["instance"], "/predict");
    let a = app.post_raw("/predict", "not json").await;
    a.problem(400);
    // Wrong type and unknown fields are malformed too, and named.
    let mut body = notch_request();
    body["initial_speed_kph"] = json!(54);
    let a = app.post("/predict", &body).await;
    assert!(a.problem(400)["detail"].as_str().unwrap_or_default().contains("initial_speed_kph"));
    let mut body = notch_request();
    body["initial_speed_kmh"] = json!("fast");
    app.post("/predict", &body).await.problem(400);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn physically_meaningless_requests_are_422_naming_field_and_bound() {
    let app = spawn_app_with(|s| s.limits.max_vehicles = 5).await;
    let cases = [
        ("/initial_speed_kmh", json!(300), "initial_speed_kmh", "250"),
        ("/initial_speed_kmh", json!(-1), "initial_speed_kmh", "0"),
        ("/adhesion", json!({"constant": 1.5}), "adhesion.constant", "1"),
        ("/adhesion", json!({"constant": 0}), "adhesion.constant", "0"),
        ("/consist", json!([]), "consist", "at least one"),
        (
            "/consist/1",
            json!({"vehicle": {"kind": "wagon", "carbody_mass_kg": -5}}),
            "consist[1].vehicle.carbody_mass_kg",
            "1000",
        ),
        ("/consist/1", json!({"preset": "wagon_loaded", "count": 6}), "consist[1].count", "5"),
        ("/consist/1", json!({"preset": "wagon_loaded", "count": 5}), "consist", "5"),
        ("/braking/control", json!({"notch": 7}), "braking.control.notch", "3"),
        ("/braking/control", json!({"pid": {"measurement": "estimated"}}), "braking.control.pid.measurement", "ideal"),
    ];
    for (pointer, value, field, bound) in cases {
        let mut body = notch_request();
        *body.pointer_mut(pointer).expect("pointer") = value;
        let a = app.post("/predict", &body).await;
        let p = a.problem(422);
        assert_eq!(p["field"], field, "{pointer}: {p}");
        let detail = p["detail"].as_str().unwrap_or_default();
        assert!(detail.contains(field) && detail.contains(bound), "{pointer}: {detail}");
    }
    assert_eq!(app.simulations(), 0);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn oversized_body_is_413_problem() {
    let app = spawn_app_with(|s| s.limits.max_body_bytes = 2048).await;
    let mut body = notch_request();
    body["track"] = json!({"gradient_permille": (0..400).map(|i| [i as f64 * 10.0, 0.0]).collect::<Vec<_>>()});
    assert!(body.to_string().len() > 2048);
    let a = app.post("/predict", &body).await;
    assert!(a.problem(413)["detail"].as_str().unwrap_or_default().contains("2048"));
    // Under the limit the same route works.
    assert_eq!(app.post("/predict", &notch_request()).await.status, 200);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn unknown_routes_and_methods_are_problems_and_request_ids_are_echoed() {
    let app = spawn_app().await;
    let a = app.get("/nowhere").await;
    assert_eq!(a.problem(404)["instance"], "/nowhere");
    let a = app.get("/spacing").await;
    a.problem(405);
    assert!(a.headers.get("allow").is_some());
    let r = app
        .client
        .post(app.url("/predict"))
        .header("x-request-id", "test-id-42")
        .header("content-type", "application/json")
        .body("{")
        .send()
        .await
        .expect("POST");
    assert_eq!(r.headers()["x-request-id"], "test-id-42");
    let p: serde_json::Value = r.json().await.expect("JSON");
    assert_eq!(p["request_id"], "test-id-42");
    // Successful answers carry a generated id.
    let ok = app.get("/healthz").await;
    assert!(!ok.headers["x-request-id"].is_empty());
}
