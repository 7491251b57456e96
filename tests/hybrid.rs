//! Hybrid fidelity (locomotives multibody, wagons lumped) against full fidelity: the stopping
//! distance within 0.5 % (or, not stopped, the same reason) and the same verdicts (`stopped`,
//! `wheel_lockup`, `lockup_vehicles`)
//! on every seed case and the air-brake cases. The long trains (study airbrake's five runs, the
//! DP-150 example and the 150-vehicle variants) take minutes at full fidelity and are ignored;
//! run them with `cargo test --release --test hybrid -- --ignored --nocapture`.

mod common;
use common::*;
use ptc_brake::engine::brakes::pneumatic::{ApplicationKind, LocomotiveAir, Pneumatic};
use ptc_brake::engine::scenario::Fidelity;
use ptc_brake::engine::vehicle::VehicleParams;
use ptc_brake::engine::Scenario;
use serde_json::Value;

/// The agreement the issue asks before hybrid may be a default (-).
const AGREEMENT: f64 = 5e-3;

/// Runs a scenario at full and at hybrid fidelity and holds them to the agreement.
fn agrees(name: &str, s: &Scenario) {
    let at = |f: Fidelity| {
        let mut s = s.clone();
        s.model.fidelity = f;
        run(&s)
    };
    let (full, hybrid) = (at(Fidelity::Full), at(Fidelity::Hybrid));
    let d = |p: &ptc_brake::engine::Prediction| p.stopping_distance_m.unwrap_or(p.distance_travelled_m);
    let rel = (d(&hybrid) - d(&full)) / d(&full);
    println!(
        "{name}: full {:.2} m ({} steps, {:.0} ms), hybrid {:.2} m ({} steps, {:.0} ms), {:+.3} %; \
         stopped {}/{}, lock-up {}/{} {:?}/{:?}",
        d(&full),
        full.solver.steps,
        full.solver.wall_time_ms,
        d(&hybrid),
        hybrid.solver.steps,
        hybrid.solver.wall_time_ms,
        100.0 * rel,
        full.stopped,
        hybrid.stopped,
        full.wheel_lockup,
        hybrid.wheel_lockup,
        full.lockup_vehicles,
        hybrid.lockup_vehicles,
    );
    assert_eq!(full.stopped, hybrid.stopped, "{name}: stopped");
    if full.stopped {
        assert!(rel.abs() <= AGREEMENT, "{name}: hybrid {} m against full {} m", d(&hybrid), d(&full));
    } else {
        // No stopping distance: where a run gives up is no answer to agree on; why is.
        assert_eq!(full.not_stopped_reason, hybrid.not_stopped_reason, "{name}: not_stopped_reason");
    }
    assert_eq!(full.wheel_lockup, hybrid.wheel_lockup, "{name}: wheel_lockup");
    assert_eq!(full.lockup_vehicles, hybrid.lockup_vehicles, "{name}: lockup_vehicles");
}

/// Every request of every seed case, `compare_with` and `requests` included.
fn seed_requests() -> Vec<(String, Value)> {
    let mut out = Vec::new();
    for c in seed_cases()["cases"].as_array().expect("cases") {
        let id = c["id"].as_str().unwrap_or("?").to_string();
        for key in ["request", "compare_with"] {
            if let Some(r) = c.get(key) {
                out.push((format!("{id} {key}"), r.clone()));
            }
        }
        for (k, r) in c.get("requests").and_then(Value::as_array).into_iter().flatten().enumerate() {
            out.push((format!("{id} requests[{k}]"), r.clone()));
        }
    }
    out
}

#[test]
fn hybrid_agrees_with_full_on_every_seed_case() {
    let cases = seed_requests();
    assert!(cases.len() >= 20, "{}", cases.len());
    for (name, r) in &cases {
        agrees(name, &scenario(r));
    }
}

/// An air-braked scenario of tests/common.rs; `agrees` sets the fidelity.
fn air(vehicles: Vec<VehicleParams>, kmh: f64, mu: f64, p: Pneumatic) -> Scenario {
    air_scenario(vehicles, kmh, mu, p, Fidelity::Auto)
}

#[test]
fn hybrid_agrees_with_full_on_the_short_air_brake_cases() {
    let fs = Pneumatic::new(ApplicationKind::FullService);
    let em = Pneumatic::new(ApplicationKind::Emergency);
    let apply = Pneumatic { locomotive: LocomotiveAir::Apply, ..fs };
    agrees("1+3 full service, locomotive applies", &air(train(1, 3), 60.0, 0.3, apply));
    for dynamic in [true, false] {
        let mut s = air(train(2, 20), 80.0, 0.3, fs);
        s.braking.dynamic_brake = dynamic;
        agrees(&format!("2+20 full service, dynamic brake {dynamic}"), &s);
    }
    let mut s = air(train(2, 20), 80.0, 0.3, apply);
    s.braking.dynamic_brake = false;
    agrees("2+20 full service, locomotives apply, no dynamic brake", &s);
    // The empty wagon's slide on low adhesion, and none on high: the lock-up verdict.
    let mut v = train(1, 0);
    v.push(VehicleParams::wagon_empty());
    for mu in [0.08, 0.3] {
        let mut s = air(v.clone(), 60.0, mu, em);
        s.braking.dynamic_brake = false;
        agrees(&format!("1 + empty wagon emergency on μ {mu}"), &s);
    }
    // A minimum service cannot hold 20 loaded wagons on 40 ‰ down: not stopped either way.
    let mut s = air(train(1, 20), 30.0, 0.3, Pneumatic::new(ApplicationKind::MinimumService));
    s.braking.dynamic_brake = false;
    s.track.gradient_permille = vec![(-10_000.0, -40.0), (100_000.0, -40.0)];
    s.model.max_distance_m = 5_000.0;
    agrees("1+20 minimum service on 40 ‰ down", &s);
}

#[test]
fn hybrid_energy_audit_balances_with_the_shoe_work() {
    let apply = Pneumatic { locomotive: LocomotiveAir::Apply, ..Pneumatic::new(ApplicationKind::FullService) };
    let mut s = air(train(1, 3), 60.0, 0.3, apply);
    s.model.energy_audit = true;
    s.model.fidelity = Fidelity::Hybrid;
    let e = run(&s).energy_audit.expect("audit");
    println!("{e:?}");
    // The tolerance of the full model's audits (tests/airbrake.rs, tests/physics.rs).
    assert!(e.relative_imbalance.abs() < 5e-3, "{e:?}");
    assert!(e.brakes_j > 0.8 * e.kinetic_lost_j, "{e:?}");
}

#[test]
#[ignore = "five 103-vehicle runs at full fidelity: minutes"]
fn hybrid_agrees_with_full_on_study_airbrake() {
    use ptc_brake::study::airbrake as study;
    for v in study::variants() {
        agrees(v.name, &scenario(&study::request(&v)));
    }
}

#[test]
#[ignore = "150 vehicles at full fidelity: minutes"]
fn hybrid_agrees_with_full_on_the_dp_150_trains() {
    let text = include_str!("../examples/requests/airbrake-dp-150.json");
    agrees("airbrake-dp-150.json", &scenario(&serde_json::from_str(text).expect("example")));
    let dp = || {
        let mut v = train(2, 98);
        v.extend(train(1, 49));
        v
    };
    let fs = Pneumatic::new(ApplicationKind::FullService);
    agrees("DP 150 emergency", &air(dp(), 80.0, 0.2, Pneumatic::new(ApplicationKind::Emergency)));
    agrees("DP 150 head-end only", &air(dp(), 80.0, 0.2, Pneumatic { dp_radio: false, ..fs }));
    agrees("DP 150 ECP", &air(dp(), 80.0, 0.2, Pneumatic { ecp: true, ..fs }));
    let mut s = air(train(2, 100), 80.0, 0.25, fs);
    s.track.gradient_permille = vec![(-10_000.0, -10.0), (100_000.0, -10.0)];
    agrees("2+100 full service on 10 ‰ down", &s);
}

/// The hybrid audit closes while its lumped cars slide on falling friction: locked axles brake
/// at μ(V)·N and that work must be counted wherever the audit puts it.
#[test]
fn hybrid_energy_audit_balances_while_cars_slide() {
    let mut s = locked_empties("hybrid");
    s.model.energy_audit = true;
    let p = run(&s);
    let e = p.energy_audit.expect("audit");
    println!("{:.2} m, lock-up {:?}, {e:?}", p.stopping_distance_m.unwrap(), p.lockup_vehicles);
    assert_eq!(p.lockup_vehicles, (1..8).collect::<Vec<_>>(), "every empty slides");
    // Measured −4.6e-6. Without the spin energy of the axles that lock (Lumped::spin_work_j)
    // it was +3.2e-2: tighter than the other audits' 0.5 % so that omission shows.
    assert!(e.relative_imbalance.abs() < 1e-3, "{e:?}");
}
