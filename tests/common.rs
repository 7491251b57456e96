//! Helpers shared by the integration tests.
#![allow(dead_code)]

use ptc_brake::api::PredictRequest;
use ptc_brake::engine::{predict, Budget, Prediction, Scenario};
use serde_json::Value;

/// The project's copy of the shared validation cases.
pub fn seed_cases() -> Value {
    let text = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/tests/data/seed-cases.json"))
        .expect("tests/data/seed-cases.json is committed");
    serde_json::from_str(&text).expect("valid JSON")
}

/// The case with this id.
pub fn case(id: &str) -> Value {
    seed_cases()["cases"]
        .as_array()
        .unwrap()
        .iter()
        .find(|c| c["id"] == id)
        .cloned()
        .unwrap_or_else(|| panic!("no case {id}"))
}

/// Parses a request value into a scenario.
pub fn scenario(v: &Value) -> Scenario {
    let r: PredictRequest = serde_json::from_value(v.clone()).expect("case request parses");
    r.into_scenario().expect("case request validates")
}

/// Runs a scenario without a budget.
pub fn run(s: &Scenario) -> Prediction {
    predict(s, &Budget::unlimited()).expect("prediction runs")
}

/// Stopping distance of a scenario (m).
pub fn distance(s: &Scenario) -> f64 {
    let p = run(s);
    assert!(p.stopped, "expected a stop: {:?}", p.not_stopped_reason);
    p.stopping_distance_m.unwrap()
}
