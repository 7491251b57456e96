//! POST /spacing.

use crate::helpers::{notch_request, slow_request, spawn_app, spawn_app_with};
use serde_json::json;

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn spacing_verdicts() {
    let app = spawn_app().await;
    let stop = app.predict(&notch_request()).await["stopping_distance_m"].as_f64().expect("stops");
    let ask = |gap: f64, leader: Option<serde_json::Value>| {
        let mut b = json!({"follower": notch_request(), "gap_m": gap, "safety_margin_m": 100});
        if let Some(l) = leader {
            b["leader"] = l;
        }
        b
    };
    let a = app.post("/spacing", &ask(2500.0, None)).await;
    assert_eq!(a.status, 200, "{}", a.body);
    assert_eq!(a.body["status"], "clear");
    assert_eq!(a.body["required_spacing_m"].as_f64(), Some(stop + 100.0));
    assert_eq!(a.body["margin_m"].as_f64(), Some(2500.0 - (stop + 100.0)));
    assert_eq!(a.body["follower"]["stopping_distance_m"].as_f64(), Some(stop));
    assert!(a.body.get("leader").is_none());
    // Margin below 10 % of the required spacing.
    let a = app.post("/spacing", &ask(stop + 100.0 + 0.05 * (stop + 100.0), None)).await;
    assert_eq!(a.body["status"], "caution", "{}", a.body);
    let a = app.post("/spacing", &ask(stop, None)).await;
    assert_eq!(a.body["status"], "violation");
    assert!(a.body["margin_m"].as_f64().unwrap_or(0.0) < 0.0);
    // An identical leader braking at the same moment is credited with its own distance.
    let a = app.post("/spacing", &ask(150.0, Some(notch_request()))).await;
    assert_eq!(a.body["required_spacing_m"].as_f64(), Some(100.0), "{}", a.body);
    assert_eq!(a.body["status"], "clear");
    assert_eq!(a.body["leader"]["stopping_distance_m"].as_f64(), Some(stop));
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_follower_that_does_not_stop_is_a_violation() {
    let app = spawn_app().await;
    let mut follower = notch_request();
    follower["model"]["max_distance_m"] = json!(100);
    let a = app.post("/spacing", &json!({"follower": follower, "gap_m": 100000, "safety_margin_m": 0})).await;
    assert_eq!(a.status, 200, "{}", a.body);
    assert_eq!(a.body["status"], "violation");
    assert!(a.body["required_spacing_m"].is_null());
    assert!(a.body["detail"].as_str().unwrap_or_default().contains("does not stop"));
    assert_eq!(a.body["follower"]["stopped"], false);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn spacing_problems_name_the_field() {
    let app = spawn_app().await;
    let a = app.post("/spacing", &json!({"follower": notch_request(), "gap_m": -1, "safety_margin_m": 100})).await;
    assert_eq!(a.problem(422)["field"], "gap_m");
    let mut leader = notch_request();
    leader["initial_speed_kmh"] = json!(999);
    let a = app
        .post("/spacing", &json!({"follower": notch_request(), "gap_m": 1, "safety_margin_m": 1, "leader": leader}))
        .await;
    assert_eq!(a.problem(422)["field"], "leader.initial_speed_kmh");
    let a = app.post("/spacing", &json!({"follower": notch_request(), "gap": 1, "safety_margin_m": 1})).await;
    a.problem(400);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_follower_that_fails_spends_no_second_budget_on_the_leader() {
    let app = spawn_app_with(|s| s.pool.simulation_budget_ms = 1).await;
    let mut train = slow_request(100);
    train["uncertainty"] = serde_json::json!({"samples": 20, "adhesion_relative_sd": 0.1});
    let body = serde_json::json!({"follower": train, "leader": train, "gap_m": 3000, "safety_margin_m": 100});
    let a = app.post("/spacing", &body).await;
    assert_eq!(a.problem(504)["type"], "/problems/simulation-budget");
    assert_eq!(app.simulations(), 1, "the follower's job ran out of its budget; the leader's never started");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn trains_spaced_as_the_answer_says_collide_no_more_often_than_its_confidence_allows() {
    // Follow the answer: a follower the required spacing behind an identical leader, both
    // braking at the same moment, in fresh independent draws of each (another seed, every draw
    // simulated at the train's own fidelity, not the rigid distances the answer's samples ran
    // at). At 95 % (the follower at P95, the leader at P5) the follower may pass the leader's
    // stopping point in at most 5 % of the pairs.
    let app = spawn_app().await;
    let train = |uncertainty: serde_json::Value| {
        json!({
            "consist": [{"preset": "locomotive_es44ac", "count": 2}, {"preset": "covered_hopper_loaded", "count": 30}],
            "initial_speed_kmh": 60.0,
            "adhesion": {"constant": 0.25},
            "braking": {"pneumatic": {"application": "full_service"}},
            "uncertainty": uncertainty,
        })
    };
    let ask = train(json!({"samples": 200}));
    let a = app.post("/spacing", &json!({"follower": ask, "leader": ask, "gap_m": 3000, "safety_margin_m": 0})).await;
    assert_eq!(a.status, 200, "{}", a.body);
    let required = a.body["required_spacing_m"].as_f64().expect("the follower stops");
    let mut draws = train(json!({"samples": 200, "seed": 7, "return_samples": true}));
    draws["model"] = json!({"distance_fidelity": "auto"});
    let samples = app.predict(&draws).await["distribution"]["samples_m"].clone();
    let stops: Vec<Option<f64>> = samples.as_array().expect("samples").iter().map(|s| s.as_f64()).collect();
    // The two trains draw independently: pair the first half with the second.
    let (follower, leader) = stops.split_at(stops.len() / 2);
    let collides = |gap: f64| {
        let hits = follower.iter().zip(leader).filter(|(f, l)| match (f, l) {
            (Some(f), Some(l)) => *f > gap + l,
            _ => true,
        });
        hits.count() as f64 / follower.len() as f64
    };
    let (at_answer, at_nominal) = (collides(required), collides(0.0));
    println!(
        "required spacing {required:.1} m: collisions {at_answer:.3} of the pairs; spaced by nominals, {at_nominal:.3}"
    );
    assert!(at_answer <= 0.05, "{at_answer} of the pairs collide at the required spacing {required} m");
    // The draws spread enough for the check to mean something: spaced by the nominal stops
    // alone (identical trains, zero spacing), they would collide far more often.
    assert!(at_nominal > 0.2, "{at_nominal}");
}
