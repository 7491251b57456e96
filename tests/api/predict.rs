//! POST and GET /predict, and agreement with `ptc-brake predict`.

use crate::helpers::{notch_request, numbers, spawn_app, spawn_app_with};
use serde_json::Value;
use std::io::Write;
use std::process::{Command, Stdio};

fn cli_predict(body: &Value) -> Value {
    let mut child = Command::new(env!("CARGO_BIN_EXE_ptc-brake"))
        .args(["predict", "-"])
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .spawn()
        .expect("run ptc-brake predict");
    child.stdin.take().expect("stdin").write_all(body.to_string().as_bytes()).expect("write request");
    let out = child.wait_with_output().expect("wait");
    assert!(out.status.success(), "ptc-brake predict failed");
    serde_json::from_slice(&out.stdout).expect("prediction JSON")
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn post_predict_gives_the_numbers_of_the_cli() {
    let app = spawn_app().await;
    let body = notch_request();
    let served = app.predict(&body).await;
    let cli = cli_predict(&body);
    assert_eq!(served["stopping_distance_m"], cli["stopping_distance_m"], "exactly the same number");
    let d = served["stopping_distance_m"].as_f64().expect("stopped");
    assert!((d - 257.0).abs() < 2.0, "{d}");
    assert_eq!(served["cache"], "miss");
    assert_eq!(served["model_version"], ptc_brake::engine::MODEL_VERSION);
    assert_eq!(numbers(&served), numbers(&cli), "the whole prediction agrees");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn get_predict_is_the_same_question_as_post() {
    let app = spawn_app().await;
    let mut body = notch_request();
    body["model"] = serde_json::json!({});
    let posted = app.predict(&body).await;
    let a = app.get("/predict?locomotives=1&wagons=2&load=loaded&speed_kmh=54&mu=0.4&motor=dc&notch=2").await;
    assert_eq!(a.status, 200, "{}", a.body);
    assert_eq!(a.body["stopping_distance_m"], posted["stopping_distance_m"]);
    assert_eq!(a.body["cache"], "hit", "the query form is the same canonical request");
    assert_eq!(app.simulations(), 1);
    // Empty wagons differ.
    let e = app.get("/predict?locomotives=1&wagons=2&load=empty&speed_kmh=54&mu=0.4&motor=dc&notch=2").await;
    assert_eq!(e.status, 200);
    assert_ne!(e.body["stopping_distance_m"], posted["stopping_distance_m"]);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn get_predict_problems_name_the_query_parameter() {
    let app = spawn_app().await;
    let a = app.get("/predict?wagons=3&speed_kmh=300&mu=0.2&notch=1").await;
    let p = a.problem(422);
    assert_eq!(p["field"], "speed_kmh");
    assert!(p["detail"].as_str().unwrap_or_default().contains("250"), "{p}");
    let a = app.get("/predict?speed_kmh=90&mu=0&notch=1").await;
    assert_eq!(a.problem(422)["field"], "mu");
    let a = app.get("/predict?locomotives=0&speed_kmh=90&mu=0.2&notch=1").await;
    assert_eq!(a.problem(422)["field"], "locomotives");
    let a = app.get("/predict?speed_kmh=90&mu=0.2&notch=4").await;
    assert_eq!(a.problem(422)["field"], "notch");
    // A service application needs its reduction; no other application reads one.
    for q in ["pneumatic=service", "pneumatic=service&reduction_kpa=30", "pneumatic=emergency&reduction_kpa=100"] {
        let a = app.get(&format!("/predict?speed_kmh=90&mu=0.2&{q}")).await;
        assert_eq!(a.problem(422)["field"], "reduction_kpa", "{q}");
    }
    // Missing or mistyped parameters are malformed.
    let a = app.get("/predict?mu=0.2").await;
    assert!(a.problem(400)["detail"].as_str().unwrap_or_default().contains("speed_kmh"), "{}", a.body);
    let a = app.get("/predict?speed_kmh=fast&mu=0.2").await;
    assert_eq!(a.problem(400)["field"], "speed_kmh");
    let a = app.get("/predict?speed_kmh=90&mu=0.2&colour=red").await;
    assert!(a.problem(400)["detail"].as_str().unwrap_or_default().contains("colour"));
    assert_eq!(app.simulations(), 0);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn get_predict_takes_a_service_application_with_its_reduction() {
    let app = spawn_app().await;
    let q = "locomotives=1&wagons=10&speed_kmh=60&mu=0.3&motor=ac&pneumatic=service&reduction_kpa=100";
    let got = app.get(&format!("/predict?{q}")).await;
    assert_eq!(got.status, 200, "{}", got.body);
    let posted = app
        .post(
            "/predict",
            &serde_json::json!({"consist": [{"preset": "locomotive_sd90mac", "count": 1},
                                            {"preset": "wagon_loaded", "count": 10}],
                                "initial_speed_kmh": 60, "adhesion": {"constant": 0.3},
                                "braking": {"motor": "ac",
                                            "pneumatic": {"application": "service", "reduction_kpa": 100}}}),
        )
        .await;
    assert_eq!(posted.status, 200, "{}", posted.body);
    assert_eq!(got.body["stopping_distance_m"], posted.body["stopping_distance_m"]);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn get_predict_without_notch_applies_the_request_default_control() {
    let app = spawn_app().await;
    let posted = app
        .post(
            "/predict",
            &serde_json::json!({"consist": [{"preset": "locomotive_sd90mac", "count": 1},
                                            {"preset": "wagon_loaded", "count": 2}],
                                "initial_speed_kmh": 54, "adhesion": {"constant": 0.4},
                                "braking": {"motor": "dc"}}),
        )
        .await;
    assert_eq!(posted.status, 200, "{}", posted.body);
    assert_eq!(posted.body["controller"]["law"], "mrac");
    let got = app.get("/predict?locomotives=1&wagons=2&speed_kmh=54&mu=0.4&motor=dc").await;
    assert_eq!(got.status, 200, "{}", got.body);
    assert_eq!(numbers(&got.body), numbers(&posted.body));
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn get_predict_checks_counts_against_the_configured_limits_by_name() {
    let app = spawn_app_with(|s| {
        s.limits.max_locomotives = 3;
        s.limits.max_vehicles = 10;
    })
    .await;
    let a = app.get("/predict?locomotives=4&speed_kmh=90&mu=0.2&notch=1").await;
    let p = a.problem(422);
    assert_eq!(p["field"], "locomotives");
    assert!(p["detail"].as_str().unwrap_or_default().contains("between 1 and 3"), "{p}");
    let a = app.get("/predict?locomotives=2&wagons=9&speed_kmh=90&mu=0.2&notch=1").await;
    let p = a.problem(422);
    assert_eq!(p["field"], "wagons");
    assert!(p["detail"].as_str().unwrap_or_default().contains("between 0 and 8"), "{p}");
    // Zero wagons is a valid question.
    assert_eq!(app.get("/predict?locomotives=1&wagons=0&speed_kmh=30&mu=0.3&notch=1").await.status, 200);
}
