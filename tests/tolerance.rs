//! The verdict must not depend on the tolerance a user picks. Looser than 1e-5 it did (false
//! wheel lock-ups), so the request caps `model.rtol` at 1e-5; here every allowed tolerance is
//! checked to give the verdict of 1e-6 on the chapter-5 cases, at full fidelity and at hybrid
//! (the fastest settings a request can choose). The measurement behind the cap is a bench:
//! `cargo bench --bench tolerance` prints its table.

mod common;
use common::*;

/// Each case at its default settings (full fidelity for these trains, rtol 1e-6) against the
/// loosest allowed tolerance, at full fidelity and at hybrid: wagons lumped at that tolerance is
/// the fastest answer a request can ask for on a short train (BENCHMARKS.md's 4-car rows,
/// `scripts/fast-timings`). Both must give the default's verdict (`stopped`, `wheel_lockup`,
/// `lockup_vehicles`) and its distance within 1e-3 (1 % is allowed for the tolerance and
/// 0.5 % for the fidelity). Measured at most 3.5e-5 at full fidelity and 5.4e-4 at hybrid
/// (ch4.5.1-loaded: 257.14 m against 257.01 m, the hybrid's own difference).
#[test]
fn the_loosest_allowed_tolerance_keeps_the_verdict_and_the_distance() {
    use ptc_brake::engine::scenario::Fidelity;
    for id in ["ch4.4-simpack", "ch4.5.1-loaded", "ch5.4.2-dc", "ch5.4.2-ac", "ch5.4.1-dc", "ch5.4.1-ac"] {
        let mut s = scenario(&case(id)["request"]);
        s.model.fidelity = Fidelity::Full;
        s.model.rtol = 1e-6;
        let p0 = run(&s);
        for fidelity in [Fidelity::Full, Fidelity::Hybrid] {
            let mut loose = s.clone();
            loose.model.fidelity = fidelity;
            loose.model.rtol = ptc_brake::api::bounds::RTOL.max;
            let p = run(&loose);
            let (d, d0) = (p.stopping_distance_m.unwrap(), p0.stopping_distance_m.unwrap());
            println!(
                "{id}, {fidelity:?}: {d0:.4} m in {} steps ({:.1} ms) → {d:.4} m in {} steps ({:.1} ms), {:+.2e}",
                p0.solver.steps,
                p0.solver.wall_time_ms,
                p.solver.steps,
                p.solver.wall_time_ms,
                (d - d0) / d0
            );
            assert_eq!(
                (p.stopped, p.wheel_lockup, &p.lockup_vehicles),
                (p0.stopped, p0.wheel_lockup, &p0.lockup_vehicles),
                "{id}, {fidelity:?}"
            );
            assert!(((d - d0) / d0).abs() < 1e-3, "{id}, {fidelity:?}: {d} against {d0}");
        }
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
