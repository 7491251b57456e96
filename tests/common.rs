//! Helpers shared by the integration tests.
#![allow(dead_code)]

use ptc_brake::api::PredictRequest;
use ptc_brake::engine::brakes::pneumatic::Pneumatic;
use ptc_brake::engine::scenario::Fidelity;
use ptc_brake::engine::vehicle::VehicleParams;
use ptc_brake::engine::{predict, Budget, Prediction, Scenario};
use serde_json::Value;

/// The project's copy of the shared validation cases.
pub fn seed_cases() -> Value {
    let text = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/validation/seed-cases.json"))
        .expect("validation/seed-cases.json is committed");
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

/// `locos` SD90MACs, `wagons` loaded wagons behind them.
pub fn train(locos: usize, wagons: usize) -> Vec<VehicleParams> {
    let mut v = vec![VehicleParams::locomotive_sd90mac(); locos];
    v.extend(std::iter::repeat_n(VehicleParams::wagon_loaded(), wagons));
    v
}

/// The request's defaults (AC, MRAC) for a consist, speed, μ and air-brake application.
pub fn air_scenario(vehicles: Vec<VehicleParams>, kmh: f64, mu: f64, p: Pneumatic, fidelity: Fidelity) -> Scenario {
    let mut s = scenario(&serde_json::json!({
        "consist": [{"preset": "locomotive_sd90mac"}],
        "initial_speed_kmh": kmh,
        "adhesion": {"constant": mu},
        "braking": {"control": {"mrac": {}}, "pneumatic": {"application": "full_service"}},
    }));
    s.vehicles = vehicles;
    s.braking.pneumatic = Some(p);
    s.model.fidelity = fidelity;
    s
}

/// 1 ES44AC + 7 empty covered hoppers with the cars' brake as issue 24 stated it (model m5's
/// empty car: NBR 0.25, no rigging loss), 80 km/h in full service on μ 0.08 at `fidelity`: every
/// car locks for most of the stop, on the falling friction of the default contact.
pub fn locked_empties(fidelity: &str) -> Scenario {
    scenario(&serde_json::json!({
        "consist": [
            {"preset": "locomotive_es44ac", "count": 1},
            {"preset": "covered_hopper_empty", "count": 7, "brake": {"net_braking_ratio": 0.25, "rigging_efficiency": 1.0}}
        ],
        "initial_speed_kmh": 80, "adhesion": {"constant": 0.08},
        "braking": {"dynamic_brake": false, "pneumatic": {"application": "full_service"}},
        "model": {"fidelity": fidelity}
    }))
}

/// The snapshot committed at `path`, to compare `now` with; `None` after writing `now` there
/// instead when `UPDATE_SNAPSHOTS` is set (a deliberate regeneration, to be explained in the
/// commit).
pub fn snapshot(path: &str, now: &Value) -> Option<Value> {
    if std::env::var_os("UPDATE_SNAPSHOTS").is_some() {
        std::fs::write(path, serde_json::to_string_pretty(now).unwrap() + "\n").unwrap();
        return None;
    }
    Some(serde_json::from_str(&std::fs::read_to_string(path).expect("snapshot committed")).unwrap())
}

/// Every entry of the object `now` equals the snapshot's at `path` (see [`snapshot`]), and no
/// entry was added or removed.
pub fn assert_matches_snapshot(path: &str, now: &Value) {
    let Some(before) = snapshot(path, now) else { return };
    assert_eq!(now.as_object().unwrap().len(), before.as_object().unwrap().len(), "cases added or removed");
    for (key, value) in now.as_object().unwrap() {
        assert_eq!(value, &before[key], "{key}: an answer moved; if intended, regenerate and say why");
    }
}
