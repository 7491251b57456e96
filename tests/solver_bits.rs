//! The integrators' answers to the last bit: the per-step cost work of issue 12 (compressed
//! assembly, in-place factorization, the Schur right-hand side by rows) was required to leave
//! every prediction bit-identical, and this pins that for the implicit method the product runs
//! on cases that exercise notch, MRAC, a μ profile, eight vehicles and a 30-vehicle train.
//! (The benchmark-only RODAS4 and 2 s-step variants were pinned here too until issue 29 took
//! them out of the engine; their entries left the file with them, the others unchanged.)
//!
//! `tests/data/solver-bits.json` holds the values as serde writes them (the shortest decimal
//! that reads back to the same f64, so equality of the text is equality of the bits). It was
//! written by the code before that work and passes unchanged after it. Floating-point results
//! can differ with another libm or compiler: regenerate deliberately with
//! `UPDATE_SNAPSHOTS=1 cargo test --release --test solver_bits` and say why in the commit.

mod common;
use common::*;
use ptc_brake::engine::scenario::{Fidelity, SolverKind};
use ptc_brake::engine::vehicle::VehicleParams;
use ptc_brake::engine::Scenario;
use serde_json::{json, Value};

const SEED_CASES: [&str; 5] =
    ["ch4.5.1-loaded", "ch4.5.6-eight-cars", "ch5.4.2-ac", "ch5.4.1-dc", "ch4.5.5-mu0.2-notch3"];

const METHODS: [(&str, SolverKind); 1] = [("implicit", SolverKind::Implicit)];

/// 1 locomotive + 29 loaded wagons, 54 km/h, μ 0.4, DC notch 2, full fidelity (the bench's
/// 30-vehicle train).
fn thirty_vehicles() -> Scenario {
    let mut consist = vec![VehicleParams::locomotive_sd90mac()];
    consist.extend(std::iter::repeat_with(VehicleParams::wagon_loaded).take(29));
    let mut s = Scenario::seed_notch(consist, 54.0, 0.4, 2);
    s.model.fidelity = Fidelity::Full;
    s
}

fn answer(s: &Scenario) -> Value {
    let p = run(s);
    json!({
        "stopping_distance_m": p.stopping_distance_m,
        "stopping_time_s": p.stopping_time_s,
        "max_normalized_creep": p.max_normalized_creep,
        "max_coupler_force_kn": p.max_coupler_force_kn,
        "wheel_lockup": p.wheel_lockup,
        "steps": p.solver.steps,
        "rejected_steps": p.solver.rejected_steps,
        "rhs_evals": p.solver.rhs_evals,
    })
}

#[test]
fn the_implicit_method_gives_the_recorded_answers_to_the_bit() {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/data/solver-bits.json");
    let mut now = serde_json::Map::new();
    let mut scenarios: Vec<(String, Scenario)> =
        SEED_CASES.iter().map(|id| (id.to_string(), scenario(&case(id)["request"]))).collect();
    scenarios.push(("thirty-vehicles-notch2".to_string(), thirty_vehicles()));
    for (id, base) in &scenarios {
        for (name, kind) in METHODS {
            let mut s = base.clone();
            s.model.solver = kind;
            now.insert(format!("{id}/{name}"), answer(&s));
        }
    }
    assert_matches_snapshot(path, &Value::Object(now));
}
