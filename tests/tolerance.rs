//! The verdict must not depend on the tolerance a user picks. Looser than 1e-5 it did (false
//! wheel lock-ups), so the request caps `model.rtol` at 1e-5; here every allowed tolerance is
//! checked to give the verdict of 1e-6 on the chapter-5 cases, and the measurement behind the
//! cap can be re-run (ignored test, --nocapture shows the table).

mod common;
use common::*;

#[test]
fn the_loosest_allowed_tolerance_keeps_the_verdict_and_the_distance() {
    for id in ["ch4.4-simpack", "ch4.5.1-loaded", "ch5.4.2-dc", "ch5.4.2-ac", "ch5.4.1-dc", "ch5.4.1-ac"] {
        let mut s = scenario(&case(id)["request"]);
        s.model.rtol = 1e-6;
        let p0 = run(&s);
        s.model.rtol = ptc_brake::api::bounds::RTOL.max;
        let p = run(&s);
        assert_eq!((p.stopped, p.wheel_lockup), (p0.stopped, p0.wheel_lockup), "{id}");
        let (d, d0) = (p.stopping_distance_m.unwrap(), p0.stopping_distance_m.unwrap());
        // The bound is 1 %; measured at most 4.1e-5 on these cases.
        assert!(((d - d0) / d0).abs() < 1e-3, "{id}: {d} against {d0}");
    }
}

#[test]
fn a_looser_tolerance_is_refused_naming_the_field() {
    let mut v = case("ch5.4.2-ac")["request"].clone();
    v["model"]["rtol"] = serde_json::json!(1e-4);
    let r: ptc_brake::api::PredictRequest = serde_json::from_value(v).unwrap();
    let e = r.into_scenario().unwrap_err();
    assert_eq!(e.field, "model.rtol");
    assert!(e.message.contains("1e-5"), "{e}");
}

#[test]
#[ignore = "a measurement: cargo test --release --test tolerance -- --ignored --nocapture"]
fn verdict_and_distance_against_rtol() {
    let cases = seed_cases();
    for c in cases["cases"].as_array().unwrap() {
        let Some(req) = c.get("request") else { continue };
        let mut base = scenario(req);
        base.model.rtol = 1e-6;
        let p0 = run(&base);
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
