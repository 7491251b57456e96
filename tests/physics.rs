//! Exact answers and invariants of the engine: closed forms, energy, convergence, and the
//! independence of the reported distance from numerical choices.

mod common;
use common::*;
use ptc_brake::engine::brakes::{Application, MotorKind};
use ptc_brake::engine::control::Measurement;
use ptc_brake::engine::resistance::ResistanceForm;
use ptc_brake::engine::scenario::{Control, Fidelity, SolverKind, GRAVITY_MPS2};
use ptc_brake::engine::vehicle::VehicleParams;
use ptc_brake::engine::Scenario;

fn loco_and(wagons: usize) -> Vec<VehicleParams> {
    let mut v = vec![VehicleParams::locomotive_sd90mac()];
    v.extend(std::iter::repeat_n(VehicleParams::wagon_loaded(), wagons));
    v
}

/// A single locomotive under constant AC torque (below the 27 km/h power crossover, above the
/// 3 km/h fade) has a closed-form stop: two linear ODE phases `m·v' = −A − c·v`, the second
/// with the brake fading in proportion to speed. The longitudinal suspensions are made stiff and
/// well damped for this test: with Table 4.1's values a wheelset under 86 kN of brake force
/// trails its bogie by 4.8 m (physics.md §7) and the carbody swings on its secondary springs
/// with a 1.8 s period, so the vehicle is not rigid on the 4 s scale of this stop.
#[test]
fn rigid_single_vehicle_under_constant_torque_matches_closed_form() {
    let loco = VehicleParams {
        primary_stiffness_x_n_per_m: 9.0e7,
        secondary_stiffness_x_n_per_m: 6.0e8,
        secondary_damping_x_ns_per_m: 1.5e7,
        ..VehicleParams::locomotive_sd90mac()
    };
    let v0_kmh = 26.0;
    let mut s = Scenario::seed_notch(vec![loco.clone()], v0_kmh, 0.4, 3);
    s.braking.motor = MotorKind::Ac;
    // The exact piecewise curve: the closed form has corners.
    s.braking.ac.corner_rounding = 0.0;
    s.braking.air_brake = None;
    s.braking.application = Application { delay_s: 0.0, ramp_s: 0.0 };
    s.model.aero_drag = false;
    s.model.resistance = ResistanceForm::Arema;
    let p = run(&s);
    assert!(!p.wheel_lockup);

    let m = loco.effective_mass_kg();
    let r0 = loco.wheel_radius_m;
    let axles = loco.axles() as f64;
    let w_ws = loco.total_mass_kg() / 1000.0 / axles;
    let roll = ResistanceForm::Arema.rolling();
    let f0 = axles * (roll.per_tonne_n * w_ws + roll.per_axle_n);
    let c = axles * roll.per_tonne_speed_ns_per_m * w_ws;
    let fb = axles * s.braking.ac.max_axle_torque_nm / r0;
    let (v0, v1, vl) = (v0_kmh / 3.6, s.braking.ac.fade_below_kmh / 3.6, s.model.low_speed_mps);
    // Time and distance for m·v' = −a − k·v from speed u0 to u1.
    let phase = |a: f64, k: f64, u0: f64, u1: f64| {
        let t = m / k * ((u0 + a / k) / (u1 + a / k)).ln();
        (t, (m / k) * (u0 - u1) - a * t / k)
    };
    let (t1, x1) = phase(fb + f0, c, v0, v1);
    let c2 = c + fb / v1;
    let (t2, x2) = phase(f0, c2, v1, vl);
    // The engine's stop: at v_low, the rest at the deceleration reached there.
    let a_end = (f0 + c2 * vl) / m;
    let (x, t) = (x1 + x2 + vl * vl / (2.0 * a_end), t1 + t2 + vl / a_end);
    let d = p.stopping_distance_m.unwrap();
    println!("closed form {x:.4} m in {t:.3} s; engine {d:.4} m in {:.3} s", p.stopping_time_s.unwrap());
    // 0.05 % in distance, 0.2 % in time: what remains is not rigid-body physics but creep
    // (the motor fades on axle speed, which is below train speed by the creepage, 0.26 %) and
    // suspension transients at the step application of the brake.
    assert!((d - x).abs() / x < 5e-4, "distance {d} vs closed form {x}");
    assert!((p.stopping_time_s.unwrap() - t).abs() / t < 2e-3, "time");
}

#[test]
fn energy_balance_over_a_whole_stop() {
    for id in ["ch4.5.1-loaded", "ch4.3-slack", "ch4.5.5-mu0.2-notch2"] {
        let mut s = scenario(&case(id)["request"]);
        s.model.energy_audit = true;
        let p = run(&s);
        let e = p.energy_audit.unwrap();
        println!("{id}: {e:?}");
        // Kinetic energy lost = work of brakes, resistances, creep and dampers + elastic
        // energy gained, within 0.5 %.
        assert!(e.relative_imbalance.abs() < 5e-3, "{id}: imbalance {}", e.relative_imbalance);
        assert!(e.brakes_j > 0.9 * e.kinetic_lost_j, "brakes do most of the work");
        assert!(e.creep_j > 0.0 && e.dampers_j > 0.0 && e.resistance_j > 0.0);
    }
}

#[test]
fn tightening_tolerances_tenfold_moves_distance_below_0_01_percent() {
    for id in ["ch4.5.1-loaded", "ch4.4-simpack", "ch4.3-slack"] {
        let s = scenario(&case(id)["request"]);
        let d1 = distance(&s);
        let mut tight = s.clone();
        tight.model.rtol /= 10.0;
        let d2 = distance(&tight);
        let rel = (d1 - d2).abs() / d2;
        println!("{id}: rtol {:e} → {d1:.5} m, {:e} → {d2:.5} m ({:.2e})", s.model.rtol, tight.model.rtol, rel);
        assert!(rel < 1e-4, "{id}: {rel:e}");
    }
}

#[test]
fn doubling_the_low_speed_threshold_moves_distance_below_5_cm() {
    for (id, motor_ac) in [("ch4.5.1-loaded", false), ("ch4.5.1-loaded", true)] {
        let mut s = scenario(&case(id)["request"]);
        if motor_ac {
            // AC brakes to standstill with no air brake: the hardest low-speed end.
            s.braking.motor = MotorKind::Ac;
            s.braking.air_brake = None;
        }
        let d1 = distance(&s);
        let mut s2 = s.clone();
        s2.model.low_speed_mps *= 2.0;
        let d2 = distance(&s2);
        println!(
            "{id} ac={motor_ac}: v_low {} → {d1:.4} m, {} → {d2:.4} m",
            s.model.low_speed_mps, s2.model.low_speed_mps
        );
        assert!((d1 - d2).abs() < 0.05, "{id}: {d1} vs {d2}");
    }
}

/// The explicit reference shares only the equations. Its cost grows with the wheel–rail creep
/// stiffness at low speed, so the suite uses a short stop; `tests/reference.rs` (ignored by
/// default) runs the chapter-4 three-car case.
#[test]
fn explicit_reference_agrees_with_implicit_on_a_short_stop() {
    let mut s = Scenario::seed_notch(loco_and(1), 30.0, 0.4, 2);
    s.model.low_speed_mps = 0.05;
    let di = distance(&s);
    let mut e = s.clone();
    e.model.solver = SolverKind::ExplicitReference;
    let pe = run(&e);
    let de = pe.stopping_distance_m.unwrap();
    println!("implicit {di:.4} m, explicit {de:.4} m in {} steps", pe.solver.steps);
    assert!((di - de).abs() / de < 2e-3, "{di} vs {de}");
}

#[test]
fn reduced_fidelity_within_2_percent_of_full_on_chapters_4_and_5() {
    let chapter_4 =
        ["ch4.4-simpack", "ch4.5.1-loaded", "ch4.5.1-empty", "ch4.5.6-five-cars", "ch4.5.6-eight-cars", "ch4.5.4-drag"];
    let chapter_5 = ["ch5.4.2-dc", "ch5.4.2-ac", "ch5.4.1-dc", "ch5.4.1-ac"];
    // Chapter 5 with the default measurement (the N/S_T table; the reduced model reads it at
    // the static axle loads) and with the ideal one.
    let runs = chapter_4
        .iter()
        .map(|&id| (id, None))
        .chain(chapter_5.iter().flat_map(|&id| [(id, None), (id, Some(Measurement::Ideal))]));
    for (id, measurement) in runs {
        let mut s = scenario(&case(id)["request"]);
        if let (Control::Mrac(m), Some(meas)) = (&mut s.braking.control, measurement) {
            m.measurement = meas;
        }
        let full = distance(&s);
        let mut r = s.clone();
        r.model.fidelity = Fidelity::Reduced;
        let red = distance(&r);
        let rel = (red - full).abs() / full;
        println!("{id} {measurement:?}: full {full:.2} m, reduced {red:.2} m ({:.2} %)", rel * 100.0);
        assert!(rel < 0.02, "{id} {measurement:?}: {rel}");
    }
}

#[test]
fn falling_gradient_beyond_the_brakes_is_reported_not_stopped() {
    let mut s = Scenario::seed_notch(loco_and(20), 60.0, 0.3, 1);
    // 40 ‰ down: a 2.8 kt train pulls harder than one locomotive's notch 1 brake holds.
    s.track.gradient_permille = vec![(-1000.0, -40.0), (100_000.0, -40.0)];
    s.model.fidelity = Fidelity::Reduced;
    s.model.max_distance_m = 5_000.0;
    let p = run(&s);
    assert!(!p.stopped);
    assert_eq!(p.stopping_distance_m, None);
    println!("{:?} after {:.0} m", p.not_stopped_reason, p.distance_travelled_m);
    assert_eq!(p.not_stopped_reason, Some(ptc_brake::engine::prediction::NotStoppedReason::GradientBeyondBrakes));
}

#[test]
fn rising_gradient_shortens_and_curves_add_resistance() {
    let s = scenario(&case("ch4.5.1-loaded")["request"]);
    let flat = distance(&s);
    let mut up = s.clone();
    up.track.gradient_permille = vec![(0.0, 5.0)];
    let mut curve = s.clone();
    curve.track.curves = vec![ptc_brake::engine::track::Curve { from_m: -100.0, to_m: 1000.0, radius_m: 300.0 }];
    let (du, dc) = (distance(&up), distance(&curve));
    println!("flat {flat:.2}, 5 ‰ up {du:.2}, 300 m curve {dc:.2}");
    assert!(du < flat && dc < flat);
    // 5 ‰ on 466.5 t is about 22.9 kN, a sizeable share of the ~100 kN brake: several metres.
    assert!(flat - du > 5.0);
    let _ = GRAVITY_MPS2;
}

#[test]
fn determinism_bit_identical_numbers() {
    let s = scenario(&case("ch4.3-slack")["request"]);
    let (mut a, mut b) = (run(&s), run(&s));
    a.solver.wall_time_ms = 0.0;
    b.solver.wall_time_ms = 0.0;
    assert_eq!(serde_json::to_string(&a).unwrap(), serde_json::to_string(&b).unwrap());
}

#[test]
fn trace_is_sampled_at_the_interval() {
    let mut s = scenario(&case("ch4.5.1-loaded")["request"]);
    s.output.trace_interval_s = Some(0.5);
    let p = run(&s);
    let tr = p.trace.unwrap();
    assert!(tr.time_s.len() > 70);
    assert!(tr.time_s.windows(2).all(|w| (w[1] - w[0] - 0.5).abs() < 1e-9));
    assert_eq!(tr.coupler_force_kn[0].len(), 2);
    assert!(tr.motor_current_a.iter().cloned().fold(0.0, f64::max) > 300.0, "DC notch 2 draws 0.585 × 552 A");
    assert!(tr.speed_kmh.windows(2).all(|w| w[1] <= w[0] + 1e-6), "speed falls monotonically under notch braking");
}

/// The balance closes while wheels slide on falling friction: the dissertation's sliding case
/// (4.5.5, notch 3 at μ 0.2) and eight empties locked under full service at full fidelity,
/// where the work a sliding wheel does against the rail is creep work at the falling μ.
#[test]
fn energy_balance_while_wheels_slide_on_falling_friction() {
    for (name, mut s) in [
        ("ch4.5.5-mu0.2-notch3", scenario(&case("ch4.5.5-mu0.2-notch3")["request"])),
        ("1 + 7 empties", locked_empties("full")),
    ] {
        s.model.energy_audit = true;
        let p = run(&s);
        let e = p.energy_audit.unwrap();
        println!("{name}: {:.2} m, lock-up {:?}, {e:?}", p.stopping_distance_m.unwrap(), p.lockup_vehicles);
        assert!(p.wheel_lockup, "{name} must slide for this test to mean anything");
        // The tolerance of the other audits (0.5 %); measured 1.3e-5 on the seed case.
        assert!(e.relative_imbalance.abs() < 5e-3, "{name}: imbalance {}", e.relative_imbalance);
        // A slide turns braking into creep work: a tenth of the energy or more goes there.
        assert!(e.creep_j > 0.1 * e.kinetic_lost_j, "{name}: creep {} of {}", e.creep_j, e.kinetic_lost_j);
    }
}
