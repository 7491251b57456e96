//! The dissertation's chapter-4 cases (validation/seed-cases.json), each held to its `check`.

mod common;
use common::*;

fn within(id: &str, got: f64, target: f64, pct: f64) {
    let dev = (got - target).abs() / target * 100.0;
    println!("{id}: {got:.1} m against {target} m ({dev:.2} %)");
    assert!(dev <= pct, "{id}: {got:.2} m is {dev:.2} % from {target} m (allowed {pct} %)");
}

#[test]
fn calibration_notch_1_simpack_comparison() {
    // 489–493 m reported; check: within 3 % of 491.
    let c = case("ch4.4-simpack");
    within("ch4.4-simpack", distance(&scenario(&c["request"])), 491.0, 3.0);
}

#[test]
fn calibration_notch_2_loaded() {
    let c = case("ch4.5.1-loaded");
    within("ch4.5.1-loaded", distance(&scenario(&c["request"])), 258.0, 3.0);
}

#[test]
fn empty_wagons_reported_not_asserted() {
    // physics.md §8: the rigid-train figure with these curves is about 165 m against the
    // seed's 197 m, an open discrepancy. Report it; hold only that the run is sane.
    let c = case("ch4.5.1-empty");
    let d = distance(&scenario(&c["request"]));
    println!("ch4.5.1-empty: {d:.1} m (seed reports 197 m; rigid-train estimate about 165 m)");
    let loaded = distance(&scenario(&case("ch4.5.1-loaded")["request"]));
    assert!(d < loaded, "lighter train must stop shorter: {d} vs {loaded}");
}

#[test]
fn validation_five_and_eight_cars() {
    within("ch4.5.6-five-cars", distance(&scenario(&case("ch4.5.6-five-cars")["request"])), 378.0, 5.0);
    within("ch4.5.6-eight-cars", distance(&scenario(&case("ch4.5.6-eight-cars")["request"])), 555.0, 5.0);
}

#[test]
fn validation_drag_shortens_the_stop_by_a_little() {
    let c = case("ch4.5.4-drag");
    let with = distance(&scenario(&c["request"]));
    let without = distance(&scenario(&c["compare_with"]));
    let diff = without - with;
    println!("ch4.5.4-drag: without drag longer by {diff:.2} m");
    assert!((0.5..=5.0).contains(&diff), "without drag the stop is longer by 0.5 to 5 m, got {diff:.3}");
}

#[test]
fn validation_slack_changes_little() {
    let c = case("ch4.3-slack");
    let slack = run(&scenario(&c["request"]));
    let linear = distance(&scenario(&c["compare_with"]));
    let diff = slack.stopping_distance_m.unwrap() - linear;
    println!("ch4.3-slack: slack minus linear {diff:.2} m");
    assert!(diff.abs() <= 3.0, "|difference| at most 3 m, got {diff:.3}");
    assert!(!slack.wheel_lockup);
}

#[test]
fn validation_mu_0_2_notch_2_peak_creep() {
    let c = case("ch4.5.5-mu0.2-notch2");
    let p = run(&scenario(&c["request"]));
    let loco = &p.peak_normalized_creep_by_axle[0];
    let mean = loco.iter().sum::<f64>() / loco.len() as f64;
    println!("ch4.5.5-mu0.2-notch2: locomotive axle peaks {loco:.3?}, mean {mean:.3}");
    assert!((mean - 0.78).abs() <= 0.05, "mean of axle peaks {mean:.3} not within 0.05 of 0.78");
    assert!(!p.wheel_lockup, "no lock-up at notch 2");
    // Weight transfer: the leading (most loaded) axle has the lowest peak.
    assert!(loco[0] < loco[loco.len() - 1], "first axle {:.3} should be below the last {:.3}", loco[0], loco[5]);
}

#[test]
fn validation_mu_0_2_notch_3_slides() {
    let c = case("ch4.5.5-mu0.2-notch3");
    let p = run(&scenario(&c["request"]));
    println!("ch4.5.5-mu0.2-notch3: max normalized creep {:.3}, lock-up {}", p.max_normalized_creep, p.wheel_lockup);
    assert!(p.max_normalized_creep >= 0.95);
    assert!(p.wheel_lockup, "notch 3 needs more adhesion than 0.2 gives");
}

#[test]
fn validation_mu_0_4_all_notches() {
    let c = case("ch4.5.5-mu0.4-all-notches");
    let mut last = f64::INFINITY;
    for (i, r) in c["requests"].as_array().unwrap().iter().enumerate() {
        let p = run(&scenario(r));
        let d = p.stopping_distance_m.unwrap();
        println!("ch4.5.5 μ=0.4 notch {}: {d:.1} m, max creep {:.3}", i + 1, p.max_normalized_creep);
        assert!(!p.wheel_lockup, "no lock-up in notch {}", i + 1);
        assert!(d < last, "distances fall as the notch rises");
        last = d;
    }
}

#[test]
fn validation_speed_growth_is_superlinear() {
    let c = case("ch4.5.3-speeds");
    let d: Vec<f64> = c["requests"].as_array().unwrap().iter().map(|r| distance(&scenario(r))).collect();
    println!("ch4.5.3: 54, 72, 90 km/h → {d:.1?} m");
    assert!(d[2] - d[1] > d[1] - d[0], "d(90) − d(72) > d(72) − d(54)");
}

#[test]
fn every_chapter_4_case_is_covered_here() {
    // A new ch4 case in the shared file must get a test: list the ones above.
    let known = [
        "ch4.4-simpack",
        "ch4.5.1-loaded",
        "ch4.5.1-empty",
        "ch4.5.6-five-cars",
        "ch4.5.6-eight-cars",
        "ch4.5.4-drag",
        "ch4.3-slack",
        "ch4.5.5-mu0.2-notch2",
        "ch4.5.5-mu0.2-notch3",
        "ch4.5.5-mu0.4-all-notches",
        "ch4.5.3-speeds",
    ];
    let chapter_5 = ["ch5.4.2-dc", "ch5.4.2-ac", "ch5.4.1-dc", "ch5.4.1-ac"];
    for c in seed_cases()["cases"].as_array().unwrap() {
        let id = c["id"].as_str().unwrap();
        if id.starts_with("ch4") {
            assert!(known.contains(&id), "chapter-4 case {id} has no test");
        }
        if id.starts_with("ch5") {
            assert!(chapter_5.contains(&id), "chapter-5 case {id} has no test");
        }
    }
}

#[test]
fn project_copy_matches_the_shared_file() {
    // Where ../shared is beside the repository (CI, the developers' machines) the project's copy
    // must equal it. A fresh clone without it skips with a printed line; CI, which always has
    // it, sets PTC_BRAKE_REQUIRE_SHARED=1 so that a missing copy fails there.
    let shared = concat!(env!("CARGO_MANIFEST_DIR"), "/../shared/validation/seed-cases.json");
    match std::fs::read_to_string(shared) {
        Ok(text) => {
            let shared: serde_json::Value = serde_json::from_str(&text).unwrap();
            assert_eq!(shared, seed_cases(), "refresh validation/seed-cases.json from ../shared/validation");
        }
        Err(e) if std::env::var_os("PTC_BRAKE_REQUIRE_SHARED").is_some() => {
            panic!("{shared}: {e}; PTC_BRAKE_REQUIRE_SHARED is set, so ../shared must be beside the repository")
        }
        Err(e) => eprintln!("skipped: not compared with {shared} ({e}); ../shared is not beside this clone"),
    }
}

/// Chapter 5: MRAC on the distance-varying adhesion stand-in (Figure 5.30) and the time-
/// varying one (Figure 5.14), DC and AC.
fn chapter_5(id: &str, target_m: Option<f64>, max_creepage: f64) {
    let c = case(id);
    let p = run(&scenario(&c["request"]));
    let ctrl = p.controller.clone().expect("MRAC reports its tracking");
    println!(
        "{id}: {:?} m, lock-up {}, at limit {:.3} s, max creepage {:.4}, couplers {:.0} kN, tracking RMS {:.4?} (worst {:.4?}), {} steps",
        p.stopping_distance_m,
        p.wheel_lockup,
        p.adhesion_limit_time_s,
        p.max_creepage,
        p.max_coupler_force_kn,
        ctrl.tracking_rms,
        ctrl.worst_tracking_rms,
        p.solver.steps
    );
    if let Some(t) = target_m {
        within(id, p.stopping_distance_m.unwrap(), t, 10.0);
    }
    assert!(!p.wheel_lockup, "{id}: no wheel lock-up");
    assert!(p.max_coupler_force_kn < 1100.0, "{id}: couplers below 1,100 kN");
    let rms = ctrl.tracking_rms.expect("unsaturated stretches after 10 s to judge tracking on");
    assert!(rms < 0.15, "{id}: y_p tracks y_m, RMS {rms}");
    assert!(ctrl.worst_tracking_rms.is_some_and(|w| w < 0.15), "{id}: every controlled axle tracks");
    assert!(p.max_creepage <= max_creepage, "{id}: creepage {} above {max_creepage}", p.max_creepage);
}

#[test]
fn chapter_5_dc_distance_profile() {
    // The independent implementation kept creepage at or below 2.1 % on this profile.
    chapter_5("ch5.4.2-dc", Some(1371.0), 0.021);
}

#[test]
fn chapter_5_ac_distance_profile() {
    chapter_5("ch5.4.2-ac", Some(1415.0), 0.021);
}

#[test]
fn chapter_5_dc_time_profile() {
    // μ falls by up to 2.75× in one step here; a brief creepage peak below the 5 % slide
    // threshold is allowed (api.md), a slide is not.
    chapter_5("ch5.4.1-dc", None, 0.05);
}

#[test]
fn chapter_5_ac_time_profile() {
    chapter_5("ch5.4.1-ac", None, 0.05);
}
