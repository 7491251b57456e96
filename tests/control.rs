//! What the controller buys: MRAC against fixed notches on falling adhesion, and the two
//! controller arrangements.

mod common;
use common::*;
use ptc_brake::engine::adhesion::{Adhesion, Interpolation, Table};
use ptc_brake::engine::brakes::MotorKind;
use ptc_brake::engine::control::{Arrangement, Measurement, MeasurementKind, MracParams, PidParams, SlopeEstimator};
use ptc_brake::engine::prediction::ControlLaw;
use ptc_brake::engine::scenario::Control;
use ptc_brake::engine::vehicle::VehicleParams;
use ptc_brake::engine::Scenario;

fn four_car(control: Control, motor: MotorKind, adhesion: Adhesion) -> Scenario {
    let mut v = vec![VehicleParams::locomotive_sd90mac()];
    v.extend(std::iter::repeat_n(VehicleParams::wagon_loaded(), 3));
    let mut s = Scenario::seed_notch(v, 90.0, 0.3, 1);
    s.braking.control = control;
    s.braking.motor = motor;
    if motor == MotorKind::Ac {
        s.braking.air_brake = None;
    }
    s.adhesion = adhesion;
    s
}

/// μ 0.3, falling to 0.05 at t = 20 s (mid-stop, about 60 km/h).
fn mu_drop() -> Adhesion {
    Adhesion::ByTime(Table { rows: vec![(0.0, 0.3), (20.0, 0.05)], interpolation: Interpolation::Step })
}

#[test]
fn mrac_survives_a_fall_from_0_3_to_0_05_where_a_safe_notch_locks() {
    for motor in [MotorKind::Dc, MotorKind::Ac] {
        // The highest notch that is safe at a steady μ = 0.3 ...
        let safe: Vec<u8> = (1..=3)
            .filter(|&n| !run(&four_car(Control::Notch { position: n }, motor, Adhesion::Constant(0.3))).wheel_lockup)
            .collect();
        let best = *safe.last().expect("some notch is safe at μ = 0.3");
        // ... locks its wheels when μ falls to 0.05.
        let notch = run(&four_car(Control::Notch { position: best }, motor, mu_drop()));
        let mrac = run(&four_car(Control::Mrac(MracParams::default()), motor, mu_drop()));
        println!(
            "{motor:?}: notch {best} lock-up {} (creepage {:.3}); MRAC lock-up {} (creepage {:.4}, at limit {:.3} s), {:.0} m",
            notch.wheel_lockup,
            notch.max_creepage,
            mrac.wheel_lockup,
            mrac.max_creepage,
            mrac.adhesion_limit_time_s,
            mrac.stopping_distance_m.unwrap()
        );
        assert!(notch.wheel_lockup, "{motor:?}: notch {best}, safe at 0.3, should lock at 0.05");
        assert!(notch.max_creepage > 0.3, "{motor:?}: the notch's wheels slide");
        // No slide under MRAC: the axle touches the limit for milliseconds and recovers.
        assert!(mrac.adhesion_limit_time_s < 0.25, "{motor:?}: {} s at the limit", mrac.adhesion_limit_time_s);
        // The instantaneous sixfold fall leaves the axle's torque above the new adhesion for
        // the few milliseconds the controller needs (DC: 38 kN·m against about 8): the creepage
        // rises to a few percent and recovers, below api.md's 5 % slide threshold.
        assert!(!mrac.wheel_lockup, "{motor:?}: MRAC must not lock (creepage {})", mrac.max_creepage);
        assert!(mrac.max_creepage < 0.045, "{motor:?}: MRAC creepage {}", mrac.max_creepage);
        // With the dissertation's measurement (S_T estimated online) too.
        let estimated =
            MracParams { measurement: Measurement::Estimated(SlopeEstimator::default()), ..MracParams::default() };
        let est = run(&four_car(Control::Mrac(estimated), motor, mu_drop()));
        println!(
            "{motor:?}: MRAC, estimated measurement: lock-up {} (creepage {:.4}, at limit {:.3} s), {:.0} m",
            est.wheel_lockup,
            est.max_creepage,
            est.adhesion_limit_time_s,
            est.stopping_distance_m.unwrap()
        );
        assert!(!est.wheel_lockup, "{motor:?}: MRAC (estimated) must not lock (creepage {})", est.max_creepage);
    }
}

#[test]
fn both_arrangements_compared_axle_by_axle() {
    // The distance stand-in of chapter 5 with AC motors: per-axle control against the
    // dissertation's one controller on the first wheelset.
    let req = &case("ch5.4.2-ac")["request"];
    for arrangement in [Arrangement::PerAxle, Arrangement::FirstAxle] {
        let mut s = scenario(req);
        s.braking.control = Control::Mrac(MracParams { arrangement, ..MracParams::default() });
        let p = run(&s);
        let c = p.controller.as_ref().unwrap();
        println!(
            "{arrangement:?}: {:.1} m, lock-up {}, at limit {:.3} s, max creepage {:.4}, axle peaks {:.3?}, tracking {:.4?}",
            p.stopping_distance_m.unwrap(),
            p.wheel_lockup,
            p.adhesion_limit_time_s,
            p.max_creepage,
            p.peak_normalized_creep_by_axle[0],
            c.tracking_rms
        );
        match arrangement {
            Arrangement::PerAxle => assert!(!p.wheel_lockup),
            // Weight transfer unloads the trailing axles; driven with the first axle's command
            // they sit at the adhesion limit: the reason per-axle control is the default.
            Arrangement::FirstAxle => assert!(p.adhesion_limit_time_s > 1.0),
        }
    }
}

#[test]
fn pid_baseline_on_the_chapter_5_cases() {
    // The tuned PID (defaults) on the same output and target: reported beside the MRAC, held
    // to the same no-slide rule.
    for id in ["ch5.4.2-dc", "ch5.4.2-ac", "ch5.4.1-dc", "ch5.4.1-ac"] {
        let mut s = scenario(&case(id)["request"]);
        let mrac = run(&s);
        s.braking.control = Control::Pid(PidParams::default());
        let pid = run(&s);
        println!(
            "{id}: MRAC {:.1} m creepage {:.4} RMS {:.4?} | PID {:.1} m creepage {:.4} RMS {:.4?}",
            mrac.stopping_distance_m.unwrap(),
            mrac.max_creepage,
            mrac.controller.as_ref().unwrap().tracking_rms,
            pid.stopping_distance_m.unwrap(),
            pid.max_creepage,
            pid.controller.as_ref().unwrap().tracking_rms
        );
        assert_eq!(pid.controller.as_ref().unwrap().law, ControlLaw::Pid);
        // Both read y_p the same way: through the table at the axle's slope.
        assert_eq!(pid.controller.as_ref().unwrap().measurement, MeasurementKind::Calibrated);
        assert_eq!(mrac.controller.as_ref().unwrap().measurement, MeasurementKind::Calibrated);
        assert!(!pid.wheel_lockup, "{id}: tuned PID must not slide");
    }
}

/// The distance stand-in of chapter 5 with the dissertation's measurement: y_p read through
/// the N/S_T table with S_T estimated online, against the ideal measurement and against the
/// default (the same table at the converged slope).
#[test]
fn estimated_measurement_holds_the_chapter_5_distance_cases() {
    for (id, reported) in [("ch5.4.2-dc", 1371.0), ("ch5.4.2-ac", 1415.0)] {
        let req = &case(id)["request"];
        let base = scenario(req);
        let with = |measurement: Measurement| {
            let mut s = base.clone();
            s.braking.control = Control::Mrac(MracParams { measurement, ..MracParams::default() });
            run(&s)
        };
        let ideal = with(Measurement::Ideal);
        let calibrated = run(&base);
        let p = with(Measurement::Estimated(SlopeEstimator::default()));
        let (d, di, dc) = (
            p.stopping_distance_m.unwrap(),
            ideal.stopping_distance_m.unwrap(),
            calibrated.stopping_distance_m.unwrap(),
        );
        let c = p.controller.as_ref().unwrap();
        println!(
            "{id}: estimated {d:.1} m (ideal {di:.1} m, {:+.1} %; calibrated {dc:.1} m, {:+.2} %), lock-up {}, max creepage {:.4}, at limit {:.3} s, tracking RMS {:.4?} (ideal {:.4?}), {} steps (ideal {}, calibrated {})",
            100.0 * (d / di - 1.0),
            100.0 * (dc / d - 1.0),
            p.wheel_lockup,
            p.max_creepage,
            p.adhesion_limit_time_s,
            c.tracking_rms,
            ideal.controller.as_ref().unwrap().tracking_rms,
            p.solver.steps,
            ideal.solver.steps,
            calibrated.solver.steps,
        );
        assert_eq!(c.measurement, MeasurementKind::Estimated);
        assert_eq!(calibrated.controller.as_ref().unwrap().measurement, MeasurementKind::Calibrated);
        // The case's check: within 10 % of the reported distance, no lock-up, RMS below 0.15.
        assert!((d / reported - 1.0).abs() < 0.10, "{id}: {d} m against {reported}");
        assert!(!p.wheel_lockup, "{id}: lock-up");
        assert!(c.tracking_rms.unwrap() < 0.15, "{id}: tracking {:?}", c.tracking_rms);
        // What the table costs: it reads y_p high on the loaded leading axles, and the
        // controller backs off on what it reads.
        assert!(d >= di, "{id}: estimated stops shorter than ideal");
        // The default carries that cost without the estimator: within 1 % of the online
        // estimate here (measured −0.4 % DC, +0.1 % AC), at the ideal measurement's steps.
        assert!((dc / d - 1.0).abs() < 0.01, "{id}: calibrated {dc} m against estimated {d} m");
        assert!(calibrated.solver.steps < 2 * ideal.solver.steps, "{id}: calibrated steps");
    }
}
