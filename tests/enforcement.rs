//! Following the enforcement answer (ptc.md "Targets and braking curves"): a train that requests
//! the brake at the answer's enforcement point, runs its reaction time and then brakes on the
//! same profile must stop at or short of the target, and not needlessly short. This closed-loop
//! check is the acceptance test of `/enforcement`; the arithmetic alone is not.
//!
//! The follower here is simulated independently of the answer: its reaction run is integrated
//! by its own explicit Euler loop (1 ms steps) under the rule ptc.md states (the speed held, a
//! falling grade under any vehicle adding speed), and its braking is a fresh run of the engine
//! from where the reaction run ends.

mod common;

use common::scenario;
use ptc_brake::engine::ptc::distribution::{quantile, sorted};
use ptc_brake::engine::ptc::enforcement::{self, shifted, Answer, Question, Status};
use ptc_brake::engine::ptc::sample_distances;
use ptc_brake::engine::scenario::GRAVITY_MPS2;
use ptc_brake::engine::{predict, Budget, Scenario};
use serde_json::{json, Value};

/// Overrun allowed when following an answer (m): the answer's start is solved on the safe side
/// of the target, and the two integrations of the reaction run (midpoint at 50 ms against
/// Euler at 1 ms) differ by millimetres over 2 s.
const NOMINAL_OVERRUN_M: f64 = 0.01;
/// The same at a confidence (m): the quantile from the followed start is the answer's within
/// the reaction run's millimetres too.
const CONFIDENCE_OVERRUN_M: f64 = 0.01;
/// A followed answer stops no further short than this (m): "not needlessly short".
const NEEDLESSLY_SHORT_M: f64 = 3.0;

fn train(locos: u32, cars: u32, load: &str, kmh: f64, track: Value) -> Scenario {
    scenario(&json!({
        "consist": [{"preset": "locomotive_es44ac", "count": locos}, {"preset": load, "count": cars}],
        "initial_speed_kmh": kmh,
        "adhesion": {"constant": 0.25},
        "braking": {"pneumatic": {"application": "full_service"}},
        "track": track,
    }))
}

/// Level for 800 m, then −8 ‰ and −12 ‰ (the descent ahead).
fn descent() -> Value {
    json!({"gradient_permille": [[0, 0], [800, 0], [1000, -8], [2000, -8], [2200, -12], [6000, -12]]})
}

fn climb() -> Value {
    json!({"gradient_permille": [[0, 0], [800, 0], [1000, 8], [2000, 8], [2200, 12], [6000, 12]]})
}

fn question(target_m: f64, target_kmh: f64) -> Question {
    Question {
        target_distance_m: target_m,
        target_speed_mps: target_kmh / 3.6,
        reaction_time_s: 2.0,
        warning_time_s: 10.0,
        confidence: 0.95,
        curve_step_mps: 40.0 / 3.6,
    }
}

/// The reaction run by the rule, integrated on its own: speed held, grade pull under each
/// vehicle's centre where it pulls forward, nothing opposing.
fn follower_reaction(s: &Scenario, from_m: f64, time_s: f64) -> (f64, f64) {
    let centres = s.vehicle_centres_m();
    let masses: Vec<f64> = s.vehicles.iter().map(|v| v.total_mass_kg()).collect();
    let total: f64 = masses.iter().sum();
    let (mut x, mut v) = (from_m, s.initial_speed_mps);
    let dt = 1e-3;
    for _ in 0..(time_s / dt).round() as usize {
        let pull: f64 = centres
            .iter()
            .zip(&masses)
            .map(|(c, m)| -m * GRAVITY_MPS2 * (s.track.gradient_at(x + c).0 / 1000.0).atan().sin())
            .sum::<f64>()
            / total;
        let a = pull.max(0.0);
        x += v * dt + 0.5 * a * dt * dt;
        v += a * dt;
    }
    (x, v)
}

/// Where the train that follows the answer from `enforcement_m` reaches the target speed (m
/// ahead of its front now): nominally, or at `confidence` over the train's uncertainty.
fn follow(s: &Scenario, q: &Question, enforcement_m: f64) -> f64 {
    let (start_m, speed_mps) = follower_reaction(s, enforcement_m, q.reaction_time_s);
    let mut from_there = shifted(s, start_m, speed_mps);
    from_there.model.end_speed_mps = q.target_speed_mps;
    let budget = Budget::unlimited();
    let d = match from_there.uncertainty.take() {
        None => predict(&from_there, &budget).expect("runs").stopping_distance_m,
        Some(u) => {
            // The draws at the train's own fidelity, not the answer's distance model: the
            // follower checks the answer by the model it is stated for.
            from_there.model.distance_fidelity = Some(ptc_brake::engine::scenario::Fidelity::Auto);
            let u = ptc_brake::engine::ptc::Uncertainty { confidence: vec![q.confidence], ..u };
            let sampled = sample_distances(&from_there, &u, None, &budget).expect("samples");
            quantile(&sorted(&sampled.distances_m), q.confidence).stopping_distance_m
        }
    };
    start_m + d.expect("the followed train gets down to the target speed")
}

fn assess(s: &Scenario, q: &Question) -> Answer {
    enforcement::assess(s, q, &Budget::unlimited()).expect("runs")
}

/// Follows the answer and checks where the train ends up; returns the stop position.
fn followed_stops_short(name: &str, s: &Scenario, q: &Question, overrun_m: f64) -> (Answer, f64) {
    let a = assess(s, q);
    let e = a.enforcement_distance_m.expect("an enforcement point");
    let stop = follow(s, q, e);
    let t = q.target_distance_m;
    println!(
        "{name}: enforcement {e:.1} m, braking start {:?} m, followed to {stop:.2} m (target {t})",
        a.braking_start_m
    );
    assert!(stop <= t + overrun_m, "{name}: the followed answer overruns the target by {:.2} m", stop - t);
    assert!(stop >= t - NEEDLESSLY_SHORT_M, "{name}: the followed answer stops {:.2} m short", t - stop);
    (a, stop)
}

#[test]
fn a_hundred_car_train_following_the_answer_stops_short_of_a_target_beyond_a_descent() {
    let s = train(3, 100, "covered_hopper_loaded", 80.0, descent());
    let q = question(3000.0, 0.0);
    let (a, _) = followed_stops_short("100 cars, descent", &s, &q, NOMINAL_OVERRUN_M);
    assert!(a.stopped && !a.wheel_lockup, "{a:?}");
    // The definition the issue retired (target − braking distance from here − v·t_r) overruns
    // on this profile: the test can tell a wrong answer from a right one.
    let mut now = s.clone();
    now.model.end_speed_mps = 0.0;
    let from_here = predict(&now, &Budget::unlimited()).expect("runs").stopping_distance_m.expect("stops");
    let old = q.target_distance_m - from_here - s.initial_speed_mps * q.reaction_time_s;
    let overrun = follow(&s, &q, old) - q.target_distance_m;
    assert!(overrun > 50.0, "the retired answer would overrun by {overrun:.1} m");
    // The descent adds speed during the reaction run when it starts on the falling grade.
    assert!(a.braking_start_speed_kmh >= 80.0);
}

#[test]
fn following_the_answer_stops_short_on_a_climb_on_level_track_and_for_a_speed_target() {
    let climb = train(2, 30, "covered_hopper_loaded", 80.0, climb());
    followed_stops_short("30 cars, climb", &climb, &question(2500.0, 0.0), NOMINAL_OVERRUN_M);
    let level = train(2, 30, "covered_hopper_loaded", 80.0, json!({}));
    let (a, _) = followed_stops_short("30 cars, level", &level, &question(2500.0, 0.0), NOMINAL_OVERRUN_M);
    // On level track the enforcement point is the curve's point at the current speed less
    // v·t_r, and the speed is held through the reaction run.
    let top = a.curve.last().expect("points");
    let v = level.initial_speed_mps;
    let e = a.enforcement_distance_m.expect("e");
    assert!((e + v * 2.0 - top.braking_start_m.expect("x")).abs() < 0.05, "{e} vs {top:?}");
    assert!((a.braking_start_speed_kmh - 80.0).abs() < 1e-9);
    let descent = train(2, 30, "covered_hopper_loaded", 80.0, descent());
    let (a, _) =
        followed_stops_short("30 cars, descent, to 40 km/h", &descent, &question(2500.0, 40.0), NOMINAL_OVERRUN_M);
    let speeds: Vec<f64> = a.curve.iter().map(|p| p.speed_kmh.round()).collect();
    assert_eq!(speeds, vec![40.0, 80.0]);
}

#[test]
fn following_the_answer_at_a_confidence_stops_short_at_that_confidence() {
    let mut r = json!({
        "consist": [{"preset": "locomotive_es44ac", "count": 2}, {"preset": "covered_hopper_loaded", "count": 30}],
        "initial_speed_kmh": 80,
        "adhesion": {"constant": 0.25},
        "braking": {"pneumatic": {"application": "full_service"}},
        "track": descent(),
        "uncertainty": {"mass_relative_sd": 0.03, "brake_force_relative_sd": 0.1, "propagation_relative_sd": 0.1,
                        "samples": 100, "seed": 11},
    });
    let s = scenario(&r);
    let q = question(2500.0, 0.0);
    let (a, _) = followed_stops_short("30 cars, descent, P95", &s, &q, CONFIDENCE_OVERRUN_M);
    assert_eq!(a.basis, enforcement::Basis::Confidence);
    let [lo, hi] = a.braking_start_ci95_m.expect("an interval");
    let x = a.braking_start_m.expect("x");
    assert!(lo.expect("lo") <= x && x <= hi.unwrap_or(f64::INFINITY), "{lo:?} ≤ {x} ≤ {hi:?}");
    // At 95 % the brake must be requested earlier than nominally.
    r.as_object_mut().unwrap().remove("uncertainty");
    let nominal = assess(&scenario(&r), &q);
    assert!(a.enforcement_distance_m < nominal.enforcement_distance_m, "{a:?} vs {nominal:?}");
    assert_eq!(nominal.basis, enforcement::Basis::Nominal);
    assert!(nominal.notes.iter().any(|n| n.contains("nominal")), "{:?}", nominal.notes);
}

#[test]
fn an_answer_from_a_run_that_slid_is_never_clear() {
    // Single-capacity empties (no empty/load device: the loaded car's rigging on the empty car,
    // NBR 0.274 as tests/airbrake.rs argues) on μ 0.06: their shoes ask more than the rail gives.
    let s = scenario(&json!({
        "consist": [{"preset": "locomotive_es44ac", "count": 2},
                    {"preset": "covered_hopper_empty", "count": 20, "brake": {"net_braking_ratio": 0.274}}],
        "initial_speed_kmh": 60,
        "adhesion": {"constant": 0.06},
        "braking": {"pneumatic": {"application": "full_service"}},
    }));
    let q = question(20_000.0, 0.0);
    let a = assess(&s, &q);
    assert!(a.wheel_lockup && !a.lockup_vehicles.is_empty(), "{a:?}");
    assert!(a.warning_distance_m.expect("w") > 0.0, "far enough to be clear by distance");
    assert_eq!(a.status, Status::Warning);
    assert!(a.detail().contains("slid"), "{}", a.detail());
}
