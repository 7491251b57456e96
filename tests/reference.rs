//! Opt-in (`cargo test --release --test reference -- --ignored`; `.ci/run` runs it): the
//! explicit reference against the implicit default on the chapter-4 three-car case. About half
//! a minute on this machine: the explicit method's step is bound by the creep stiffness, which
//! grows as 1/V towards standstill.

mod common;
use common::*;
use ptc_brake::engine::scenario::SolverKind;

#[test]
#[ignore = "long: explicit integration of a full stop (~30 s)"]
fn explicit_reference_agrees_with_implicit_on_the_three_car_case() {
    let s = scenario(&case("ch4.5.1-loaded")["request"]);
    let pi = run(&s);
    let mut e = s.clone();
    e.model.solver = SolverKind::ExplicitReference;
    let pe = run(&e);
    let (di, de) = (pi.stopping_distance_m.unwrap(), pe.stopping_distance_m.unwrap());
    println!(
        "implicit {di:.4} m ({} steps, {:.1} ms), explicit {de:.4} m ({} steps, {:.0} ms): {:.0}× faster",
        pi.solver.steps,
        pi.solver.wall_time_ms,
        pe.solver.steps,
        pe.solver.wall_time_ms,
        pe.solver.wall_time_ms / pi.solver.wall_time_ms
    );
    assert!((di - de).abs() / de < 2e-3, "{di} vs {de}");
    assert!((pi.max_coupler_force_kn - pe.max_coupler_force_kn).abs() / pe.max_coupler_force_kn < 1e-2);
}
