//! Rigid fidelity against hybrid (divan), on the train ALTRIOS was compared on (BENCHMARKS.md):
//! 2 ES44AC + 100 loaded covered hoppers from 80 km/h, full service, air brake only, μ 0.3.
//!
//! * `stop`: one stop to standstill on level track, at `hybrid` (the default for this train),
//!   at `rigid`, and at `rigid` as the runs whose distance is all that is asked of them
//!   (`Scenario::for_distance`: samples, braking-curve points, start searches) run it.
//! * `plain_samples`: `POST /predict`'s work for a P99 with plain sampling on a 10 ‰ descent
//!   (adhesion sd 10 %, mass 5 %, brake force 10 %): the nominal run at hybrid, then the draws at
//!   the distance fidelity, 1,000 of them at `rigid` and, as the baseline in the same run, 100 at
//!   `hybrid` (1,000 would take half a minute per sample).
//! * `enforcement`: `POST /enforcement`'s work at 95 % with 1,000 screened samples, the target
//!   3 km ahead on the descent, reaction 8 s, curve in 10 km/h steps; the draws, curve points and
//!   start searches at `rigid` (the default) and, as the baseline, at `hybrid`.
//!
//! Sample counts are small: a hybrid enforcement takes tens of seconds.

use divan::{black_box, Bencher};
use ptc_brake::engine::ptc::enforcement::{assess, Question};
use ptc_brake::engine::ptc::{Scheme, Spreads, Uncertainty};
use ptc_brake::engine::scenario::Fidelity;
use ptc_brake::engine::units::kmh_to_mps;
use ptc_brake::engine::{predict, Budget, Scenario};

fn train(grade_permille: f64) -> Scenario {
    let mut r = serde_json::json!({
        "consist": [{"preset": "locomotive_es44ac", "count": 2},
                    {"preset": "covered_hopper_loaded", "count": 100}],
        "initial_speed_kmh": 80.0,
        "adhesion": {"constant": 0.3},
        "braking": {"dynamic_brake": false, "pneumatic": {"application": "full_service"}},
    });
    if grade_permille != 0.0 {
        r["track"] = serde_json::json!({"gradient_permille": [[-10000.0, grade_permille], [20000.0, grade_permille]]});
    }
    let req: ptc_brake::api::PredictRequest = serde_json::from_value(r).expect("request");
    req.into_scenario().expect("valid")
}

fn fidelity(name: &str) -> Fidelity {
    if name.starts_with("rigid") {
        Fidelity::Rigid
    } else {
        Fidelity::Hybrid
    }
}

fn uncertainty(samples: usize, confidence: f64, scheme: Scheme) -> Uncertainty {
    Uncertainty {
        spreads: Spreads {
            adhesion_relative_sd: 0.1,
            mass_relative_sd: 0.05,
            brake_force_relative_sd: 0.1,
            ..Spreads::EXACT
        },
        samples,
        confidence: vec![confidence],
        scheme,
        ..Uncertainty::default()
    }
}

#[divan::bench(args = ["hybrid", "rigid", "rigid_distance_only"], sample_count = 10, sample_size = 1)]
fn stop(b: Bencher, f: &str) {
    let mut s = train(0.0);
    s.model.fidelity = fidelity(f);
    if f == "rigid_distance_only" {
        // As a sample, a braking curve's point or a start search runs it.
        s.model.distance_fidelity = Some(Fidelity::Rigid);
        s = s.for_distance();
    }
    b.bench(|| black_box(predict(black_box(&s), &Budget::unlimited()).expect("stop")));
}

#[divan::bench(args = [("rigid", 1000), ("hybrid", 100)], sample_count = 3, sample_size = 1)]
fn plain_samples(b: Bencher, (f, n): (&str, usize)) {
    let mut s = train(-10.0);
    s.model.distance_fidelity = Some(fidelity(f));
    s.uncertainty = Some(uncertainty(n, 0.99, Scheme::Plain));
    b.bench(|| black_box(predict(black_box(&s), &Budget::unlimited()).expect("samples")));
}

#[divan::bench(args = ["rigid", "hybrid"], sample_count = 1, sample_size = 1)]
fn enforcement(b: Bencher, f: &str) {
    let mut s = train(-10.0);
    s.model.distance_fidelity = Some(fidelity(f));
    s.uncertainty = Some(uncertainty(1000, 0.95, Scheme::Screened));
    let q = Question {
        target_distance_m: 3000.0,
        target_speed_mps: 0.0,
        reaction_time_s: 8.0,
        warning_time_s: 8.0,
        confidence: 0.95,
        curve_step_mps: kmh_to_mps(10.0),
    };
    b.bench(|| black_box(assess(black_box(&s), &q, &Budget::unlimited()).expect("answer")));
}

fn main() {
    divan::main();
}
