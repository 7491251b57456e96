//! Chapter 6: square-wave plant disturbances against the MRAC, from the cases file's
//! `robustness_chapter_6` block, each held to its check.

mod common;
use common::*;
use ptc_brake::engine::control::Measurement;
use ptc_brake::engine::disturbance::{Disturbance, Target};
use ptc_brake::engine::scenario::Control;

fn target(name: &str) -> Target {
    match name {
        "coupler_stiffness_and_damping" => Target::CouplerStiffnessAndDamping,
        "primary_suspension" => Target::PrimarySuspension,
        "longitudinal_creepage" => Target::LongitudinalCreepage,
        "normal_load" => Target::NormalLoad,
        "braking_torque" => Target::BrakingTorque,
        other => panic!("unknown chapter-6 target {other}"),
    }
}

#[test]
fn every_chapter_6_disturbance_stops_within_5_percent_without_lockup() {
    // With the default measurement (y_p read through the N/S_T table) and the ideal one.
    for measurement in [None, Some(Measurement::Ideal)] {
        let file = seed_cases();
        let block = &file["robustness_chapter_6"];
        let base_id = block["base"].as_str().unwrap();
        let switches: Vec<f64> =
            block["switch_times_s"].as_array().unwrap().iter().map(|v| v.as_f64().unwrap()).collect();
        let mut base = scenario(&case(base_id)["request"]);
        if let (Control::Mrac(m), Some(meas)) = (&mut base.braking.control, measurement) {
            m.measurement = meas;
        }
        let undisturbed = run(&base);
        let d0 = undisturbed.stopping_distance_m.unwrap();
        println!("{base_id} {measurement:?} undisturbed: {d0:.1} m");
        for d in block["disturbances"].as_array().unwrap() {
            let name = d["target"].as_str().unwrap();
            let mut s = base.clone();
            s.model.disturbances = vec![Disturbance {
                target: target(name),
                amplitude: d["amplitude"].as_f64().unwrap(),
                switch_times_s: switches.clone(),
            }];
            let p = run(&s);
            let dist = p.stopping_distance_m.unwrap();
            let rms = p.controller.as_ref().and_then(|c| c.worst_tracking_rms).expect("tracking judged");
            println!(
                "{name} ±{}: {dist:.1} m ({:+.2} %), lock-up {}, at limit {:.3} s, max creepage {:.4}, worst tracking RMS {rms:.4}",
                d["amplitude"],
                (dist - d0) / d0 * 100.0,
                p.wheel_lockup,
                p.adhesion_limit_time_s,
                p.max_creepage
            );
            assert!((dist - d0).abs() / d0 < 0.05, "{name}: {dist} m against {d0} m");
            assert!(!p.wheel_lockup, "{name}: lock-up");
            match measurement {
                // Ideal: the controller sees the true y_p and keeps it on y_m.
                Some(_) => assert!(rms < 0.05, "{name}: tracking RMS {rms}"),
                // Read through the table, the true y_p sits off y_m by the reading's error,
                // which a creepage or load the sensors do not see (±20 %) shifts further: held
                // to the chapter-5 bound instead (measured 0.143 at the worst).
                None => assert!(rms < 0.15, "{name}: tracking RMS {rms}"),
            }
        }
    }
}
