//! Snapshot of the integrator's work on canonical cases: a change in step counts shows up in
//! review as a diff of `tests/data/solver-stats.json`. Regenerate deliberately with
//! `UPDATE_SNAPSHOTS=1 cargo test --release --test solver_snapshot`.

mod common;
use common::*;
use serde_json::{json, Value};

const CASES: [&str; 6] =
    ["ch4.4-simpack", "ch4.5.1-loaded", "ch4.3-slack", "ch4.5.5-mu0.2-notch3", "ch5.4.2-dc", "ch5.4.1-ac"];

#[test]
fn solver_statistics_match_the_snapshot() {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/data/solver-stats.json");
    let mut now = serde_json::Map::new();
    for id in CASES {
        let p = run(&scenario(&case(id)["request"]));
        let r = &p.solver;
        now.insert(
            id.to_string(),
            json!({
                "method": r.method, "states": r.states, "steps": r.steps, "rejected_steps": r.rejected_steps,
                "rhs_evals": r.rhs_evals, "jacobian_evals": r.jacobian_evals, "lu_factorizations": r.lu_factorizations,
                "stopping_distance_m": p.stopping_distance_m.map(|d| (d * 1e3).round() / 1e3),
            }),
        );
    }
    assert_matches_snapshot(path, &Value::Object(now));
}
