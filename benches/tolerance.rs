//! The measurement behind the cap on `model.rtol` (1e-5, `api::bounds::RTOL`): every seed case
//! at rtol 1e-3 … 1e-5 against 1e-6, its verdict (`stopped`, `wheel_lockup`) and its distance.
//! Looser than 1e-5 the verdict moved (false wheel lock-ups); tests/tolerance.rs holds every
//! allowed tolerance to the verdict of 1e-6. A table, not a timing:
//! `cargo bench --bench tolerance`.

use ptc_brake::api::PredictRequest;
use ptc_brake::engine::{predict, Budget, Prediction, Scenario};
use ptc_brake::study::seed::EMBEDDED_CASES;

fn run(s: &Scenario) -> Prediction {
    predict(s, &Budget::unlimited()).expect("a seed case runs")
}

fn main() {
    let cases: serde_json::Value = serde_json::from_str(EMBEDDED_CASES).expect("the embedded cases parse");
    for c in cases["cases"].as_array().into_iter().flatten() {
        let Some(req) = c.get("request") else { continue };
        let r: PredictRequest = serde_json::from_value(req.clone()).expect("a seed request parses");
        let mut base = r.into_scenario().expect("a seed request validates");
        base.model.rtol = 1e-6;
        let p0 = run(&base);
        // Past the request's bound on purpose: the table shows why the bound is where it is.
        for rtol in [1e-3, 3e-4, 1e-4, 1e-5] {
            let mut s = base.clone();
            s.model.rtol = rtol;
            let p = run(&s);
            let rel = match (p.stopping_distance_m, p0.stopping_distance_m) {
                (Some(a), Some(b)) => (a - b) / b,
                _ => f64::NAN,
            };
            println!(
                "{:28} rtol {rtol:e}: stopped {} lockup {} (ref {} {}), distance {:+.3e} rel, steps {} vs {}",
                c["id"].as_str().unwrap_or("?"),
                p.stopped,
                p.wheel_lockup,
                p0.stopped,
                p0.wheel_lockup,
                rel,
                p.solver.steps,
                p0.solver.steps
            );
        }
    }
}
