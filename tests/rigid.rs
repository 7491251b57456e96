//! Rigid fidelity (the train as one body, every vehicle's forces, quasi-static couplers) against
//! hybrid: the stopping distance within 0.1 % and the same verdicts (`stopped`, `wheel_lockup`,
//! `lockup_vehicles`) on the air-braked cases ALTRIOS was compared on
//! (`../shared/tools/altrios/cases.py`, written out here so the test needs nothing beside the
//! clone), the vehicle library's presets, distributed power, and slides.

mod common;
use common::*;
use ptc_brake::engine::scenario::Fidelity;
use ptc_brake::engine::{Prediction, Scenario};
use serde_json::{json, Value};

/// How close rigid's stopping distance must come to hybrid's (-): 0.1 %, the agreement that lets
/// it stand in for hybrid where only distances are needed.
const AGREEMENT: f64 = 1e-3;

fn at(s: &Scenario, f: Fidelity) -> Prediction {
    let mut s = s.clone();
    s.model.fidelity = f;
    run(&s)
}

fn d(p: &Prediction) -> f64 {
    p.stopping_distance_m.unwrap_or(p.distance_travelled_m)
}

/// Runs a scenario at hybrid and at rigid fidelity and holds them to the agreement; returns the
/// relative difference.
fn agrees(name: &str, s: &Scenario) -> f64 {
    let (hybrid, rigid) = (at(s, Fidelity::Hybrid), at(s, Fidelity::Rigid));
    let rel = (d(&rigid) - d(&hybrid)) / d(&hybrid);
    println!(
        "{name}: hybrid {:.2} m ({} steps, {:.1} ms), rigid {:.2} m ({} steps, {:.2} ms), {:+.4} %; \
         stopped {}/{}, lock-up {}/{} {:?}/{:?}, coupler {:.0}/{:.0} kN",
        d(&hybrid),
        hybrid.solver.steps,
        hybrid.solver.wall_time_ms,
        d(&rigid),
        rigid.solver.steps,
        rigid.solver.wall_time_ms,
        100.0 * rel,
        hybrid.stopped,
        rigid.stopped,
        hybrid.wheel_lockup,
        rigid.wheel_lockup,
        hybrid.lockup_vehicles,
        rigid.lockup_vehicles,
        hybrid.max_coupler_force_kn,
        rigid.max_coupler_force_kn,
    );
    assert_eq!(rigid.solver.fidelity, "rigid");
    assert_eq!(hybrid.stopped, rigid.stopped, "{name}: stopped");
    if hybrid.stopped {
        assert!(rel.abs() <= AGREEMENT, "{name}: rigid {} m against hybrid {} m", d(&rigid), d(&hybrid));
    } else {
        assert_eq!(hybrid.not_stopped_reason, rigid.not_stopped_reason, "{name}: not_stopped_reason");
    }
    assert_eq!(hybrid.wheel_lockup, rigid.wheel_lockup, "{name}: wheel_lockup");
    assert_eq!(hybrid.lockup_vehicles, rigid.lockup_vehicles, "{name}: lockup_vehicles");
    rel
}

/// The ALTRIOS comparison's request (cases.py `derive`): ES44ACs and loaded covered hoppers from
/// 80 km/h, air brake only.
fn oracle(locos: usize, cars: usize, application: &str, grade_permille: f64, instant: bool) -> Value {
    let mut r = json!({
        "consist": [{"preset": "locomotive_es44ac", "count": locos},
                    {"preset": "covered_hopper_loaded", "count": cars}],
        "initial_speed_kmh": 80.0,
        "adhesion": {"constant": 0.3},
        "braking": {"dynamic_brake": false, "pneumatic": {"application": application}},
    });
    if instant {
        r["braking"]["pneumatic"]["ecp"] = json!(true);
        r["braking"]["pneumatic"]["cylinder_time_constant_s"] = json!(0.0);
    }
    if grade_permille != 0.0 {
        r["track"] = json!({"gradient_permille": [[-10000.0, grade_permille], [20000.0, grade_permille]]});
    }
    r
}

#[test]
fn rigid_agrees_with_hybrid_on_the_altrios_cases() {
    let cases = [
        ("a full service level", oracle(2, 100, "full_service", 0.0, false)),
        ("b emergency level", oracle(2, 100, "emergency", 0.0, false)),
        ("c full service 10 ‰ down", oracle(2, 100, "full_service", -10.0, false)),
        ("c2 full service 10 ‰ up", oracle(2, 100, "full_service", 10.0, false)),
        ("d 1+5 full service level", oracle(1, 5, "full_service", 0.0, false)),
        ("e instant (ECP, τ 0) level", oracle(2, 100, "full_service", 0.0, true)),
    ];
    for (name, r) in cases {
        agrees(name, &scenario(&r));
    }
}

#[test]
fn rigid_agrees_with_hybrid_on_the_library_and_distributed_power() {
    let consist = |c: Value| {
        json!({
            "consist": c,
            "initial_speed_kmh": 70.0,
            "adhesion": {"constant": 0.25},
            "braking": {"dynamic_brake": false, "pneumatic": {"application": "full_service"}},
        })
    };
    let mixed = consist(json!([
        {"preset": "locomotive_et44ac", "count": 2},
        {"preset": "tank_car_loaded", "count": 20},
        {"preset": "gondola_loaded", "count": 20},
        {"preset": "covered_hopper_empty", "count": 10},
        {"preset": "tank_car_empty", "count": 10},
    ]));
    agrees("2 ET44AC + tanks, gondolas and empties", &scenario(&mixed));
    let dp = consist(json!([
        {"preset": "locomotive_es44ac", "count": 2},
        {"preset": "covered_hopper_loaded", "count": 50},
        {"preset": "locomotive_es44ac", "count": 1},
        {"preset": "covered_hopper_loaded", "count": 50},
    ]));
    agrees("distributed power 2+50+1+50", &scenario(&dp));
    let mut profile = scenario(&consist(json!([
        {"preset": "locomotive_sd40_2", "count": 3},
        {"preset": "covered_hopper_loaded", "count": 60},
    ])));
    profile.track.gradient_permille = vec![(0.0, 0.0), (300.0, -12.0), (900.0, -12.0), (1200.0, 4.0)];
    agrees("3 SD40-2 + 60 on a falling then rising profile", &profile);
}

#[test]
fn rigid_agrees_with_hybrid_with_the_dynamic_brake() {
    // The locomotives' dynamic brake under MRAC (the request's default control), air brake on
    // the cars: the reference models are the rigid model's states as they are the reduced one's.
    let r = json!({
        "consist": [{"preset": "locomotive_es44ac", "count": 2}, {"preset": "covered_hopper_loaded", "count": 40}],
        "initial_speed_kmh": 80.0,
        "adhesion": {"constant": 0.3},
        "braking": {"dynamic_brake": true, "pneumatic": {"application": "full_service"}},
    });
    agrees("2 ES44AC dynamic brake + 40 air", &scenario(&r));
}

/// Single-capacity empties (NBR 0.274, tests/enforcement.rs) in emergency on μ 0.06: the group
/// finds them at their limit, and the repeated run slides them one by one.
fn sliding_empties() -> Scenario {
    scenario(&json!({
        "consist": [{"preset": "locomotive_es44ac", "count": 1},
                    {"preset": "covered_hopper_empty", "count": 5, "brake": {"net_braking_ratio": 0.274}},
                    {"preset": "covered_hopper_loaded", "count": 5}],
        "initial_speed_kmh": 60.0,
        "adhesion": {"constant": 0.06},
        "braking": {"dynamic_brake": false, "pneumatic": {"application": "emergency"}},
    }))
}

#[test]
fn a_sliding_wagon_slides_at_rigid_fidelity_too() {
    let s = sliding_empties();
    agrees("1 + 5 single-capacity empties + 5 loaded, emergency on μ 0.06", &s);
    let rigid = at(&s, Fidelity::Rigid);
    assert!(rigid.wheel_lockup, "the empties slide");
    assert!(rigid.lockup_vehicles.iter().all(|&i| (1..=5).contains(&i)), "{:?}", rigid.lockup_vehicles);
}

#[test]
fn a_rigid_train_stops_where_the_exact_integral_says() {
    // ECP emergency with an instantaneous cylinder on level track without drag: every shoe at
    // its full force from the start, so the train's retarding force is a function of its speed
    // alone, F(v) = μ_s(v)·ΣF_n + A + B·v, and the exact distance is ∫ m_eff v/F(v) dv from 0
    // to v0 (a quadrature of the tabulated shoe friction, far finer than any tolerance here).
    let r = json!({
        "consist": [{"preset": "locomotive_es44ac", "count": 1}, {"preset": "covered_hopper_loaded", "count": 20}],
        "initial_speed_kmh": 60.0,
        "adhesion": {"constant": 0.3},
        "braking": {"dynamic_brake": false,
                    "pneumatic": {"application": "emergency", "ecp": true, "cylinder_time_constant_s": 0.0}},
        "model": {"aero_drag": false},
    });
    let s = scenario(&r);
    let p = at(&s, Fidelity::Rigid);
    let pneumatic = s.braking.pneumatic.expect("pneumatic");
    let rolling = s.model.resistance.rolling();
    let (mut m_eff, mut shoes_n) = (0.0, 0.0);
    for v in &s.vehicles {
        m_eff += v.effective_mass_kg();
        if pneumatic.applies_on(v) {
            shoes_n += v.brake.shoe_force_n(v.total_mass_kg(), pneumatic.target_kpa()) * v.brake.friction_factor;
        }
    }
    let force = |speed: f64| {
        let shoe = v_shoe(speed) * shoes_n;
        let resistance: f64 = s
            .vehicles
            .iter()
            .map(|v| v.axles() as f64 * rolling.force(v.total_mass_kg() / 1000.0 / v.axles() as f64, speed, 1e-12).0)
            .sum();
        shoe + resistance
    };
    let v0 = 60.0 / 3.6;
    let n = 200_000;
    let h = v0 / n as f64;
    let exact: f64 = (0..n).map(|k| (k as f64 + 0.5) * h).map(|v| m_eff * v / force(v) * h).sum();
    let got = d(&p);
    println!("ECP emergency, instantaneous cylinders: rigid {got:.3} m, exact {exact:.3} m");
    // The Coulomb-like forces turn on through standstill over ε (a tenth of
    // model.low_speed_mps) rather than at once: centimetres at the very end.
    assert!((got - exact).abs() < 0.05, "rigid {got} m against exact {exact} m");
}

/// Composition-shoe friction at a speed (m/s).
fn v_shoe(speed_mps: f64) -> f64 {
    ptc_brake::engine::brakes::pneumatic::Shoe::Composition.friction(speed_mps * 3.6, 0.0).0
}

/// A run whose distance is all that is asked of it (`Scenario::for_distance`: a sample, a
/// braking-curve point, a start search) against the full rigid run of the same train: the same
/// stop to the bit and the same verdicts, wherever the group's wagons are cleared by the bound at
/// once, one by one, or found at their limit and run again on their own.
fn distance_only_agrees(name: &str, s: &Scenario) {
    let mut full = s.clone();
    full.model.fidelity = Fidelity::Rigid;
    full.model.distance_fidelity = Some(Fidelity::Rigid);
    let quick = full.for_distance();
    assert!(quick.output.distance_only && quick.fidelity() == Fidelity::Rigid);
    let (f, q) = (run(&full), run(&quick));
    println!(
        "{name}: {:?} m in {:.2} ms, distance only {:?} m in {:.2} ms; lock-up {:?}",
        f.stopping_distance_m, f.solver.wall_time_ms, q.stopping_distance_m, q.solver.wall_time_ms, f.lockup_vehicles
    );
    assert_eq!(f.stopping_distance_m.map(f64::to_bits), q.stopping_distance_m.map(f64::to_bits), "{name}: distance");
    assert_eq!(f.stopping_time_s.map(f64::to_bits), q.stopping_time_s.map(f64::to_bits), "{name}: time");
    assert_eq!(f.distance_travelled_m.to_bits(), q.distance_travelled_m.to_bits(), "{name}: travelled");
    assert_eq!((f.stopped, f.not_stopped_reason), (q.stopped, q.not_stopped_reason), "{name}: stopped");
    assert_eq!((f.wheel_lockup, &f.lockup_vehicles), (q.wheel_lockup, &q.lockup_vehicles), "{name}: lock-up");
    assert_eq!(f.solver.steps, q.solver.steps, "{name}: steps");
}

#[test]
fn a_distance_only_run_stops_where_the_full_run_does() {
    distance_only_agrees("a full service level", &scenario(&oracle(2, 100, "full_service", 0.0, false)));
    distance_only_agrees("b emergency level", &scenario(&oracle(2, 100, "emergency", 0.0, false)));
    distance_only_agrees("c full service 10 ‰ down", &scenario(&oracle(2, 100, "full_service", -10.0, false)));
    distance_only_agrees("c2 full service 10 ‰ up", &scenario(&oracle(2, 100, "full_service", 10.0, false)));
    distance_only_agrees("e instant (ECP, τ 0)", &scenario(&oracle(2, 100, "full_service", 0.0, true)));
    let mut profile = scenario(&oracle(3, 60, "full_service", 0.0, false));
    profile.track.gradient_permille = vec![(0.0, 0.0), (300.0, -12.0), (900.0, -12.0), (1200.0, 4.0)];
    distance_only_agrees("a falling then rising profile", &profile);
    let mixed = json!({
        "consist": [{"preset": "locomotive_et44ac", "count": 2}, {"preset": "tank_car_loaded", "count": 20},
                    {"preset": "covered_hopper_empty", "count": 10}, {"preset": "locomotive_es44ac", "count": 1},
                    {"preset": "gondola_loaded", "count": 20}],
        "initial_speed_kmh": 70.0,
        "adhesion": {"constant": 0.25},
        "braking": {"dynamic_brake": true, "pneumatic": {"application": "full_service"}},
    });
    distance_only_agrees("mixed library consist, DP, dynamic brake", &scenario(&mixed));
    // Empties that slide (the group finds them at their limit, the run is repeated), and
    // empties near their limit on a descent, every car with its own sampled brake and mass.
    let s = sliding_empties();
    distance_only_agrees("sliding single-capacity empties", &s);
    assert!(run(&s.for_distance()).wheel_lockup, "the empties slide in a distance-only run too");
    let mut near = oracle(2, 50, "emergency", -8.0, false);
    near["consist"][1]["preset"] = json!("covered_hopper_empty");
    near["adhesion"] = json!({"constant": 0.09});
    let near = scenario(&near);
    let u = ptc_brake::engine::ptc::Uncertainty {
        spreads: ptc_brake::engine::ptc::SOURCED,
        samples: 3,
        ..Default::default()
    };
    for (k, f) in u.draws(&near).iter().enumerate() {
        distance_only_agrees(
            &format!("empties on μ 0.09, 8 ‰ down, draw {k}"),
            &ptc_brake::engine::ptc::uncertainty::perturb(&near, f),
        );
    }
}
