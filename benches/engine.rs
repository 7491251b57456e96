//! Engine benchmarks (divan): whole braking runs to standstill.
//!
//! * `three_car`: case `ch4.5.1-loaded` of the seed file (1 locomotive + 2 loaded wagons,
//!   54 km/h, μ 0.4, DC notch 2, seed resistance), implicit Rosenbrock against the explicit
//!   Dormand–Prince reference.
//! * `full_fidelity`: 1 locomotive + n − 1 loaded wagons, 54 km/h, notch 2, n = 4, 30, 150.
//! * `hybrid_fidelity`, `reduced_fidelity`: the same for n = 150 at those fidelities.
//! * `airbrake_dp_150`: the 150-vehicle distributed-power train of
//!   `examples/requests/airbrake-dp-150.json` under a full-service air-brake application, full
//!   hybrid and reduced.
//! * `mrac_four_car`: 1 locomotive + 3 loaded wagons, 90 km/h, AC motors, per-axle MRAC (the
//!   default control, calibrated measurement), at a constant μ = 0.2 and on chapter 5's
//!   distance profile (case `ch5.4.2-ac`); `mrac_four_car_ac_ideal` the same with the ideal
//!   measurement as the baseline; the estimated measurement in the statistics only.
//!
//! * `contact_law`: three of those stops under the saturating contact (eq 2.12, the before)
//!   and falling friction (the default, `FALLING = 1`), in the same run.
//!
//! Only what the product runs is benchmarked: the befores of earlier versions (RODAS4, the
//! implicit method's 2 s steps) are in BENCHMARKS.md with the commits they ran on.
//!
//! Before the timings, `main` prints each scenario's solver statistics (steps, LU
//! factorizations, states) from one run, so BENCHMARKS.md can put work beside time.
//! Sample counts are small so that `cargo bench` finishes in minutes: the explicit reference
//! alone takes seconds per run.

use divan::{black_box, Bencher};
use ptc_brake::api::PredictRequest;
use ptc_brake::engine::scenario::{Fidelity, SolverKind};
use ptc_brake::engine::vehicle::VehicleParams;
use ptc_brake::engine::{predict, Budget, Scenario};

/// A request of the project's copy of the seed file, so the bench runs exactly a validated case.
fn seed_case(id: &str) -> Scenario {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/validation/seed-cases.json");
    let text = std::fs::read_to_string(path).expect("seed cases file");
    let file: serde_json::Value = serde_json::from_str(&text).expect("seed cases JSON");
    let cases = file["cases"].as_array().expect("cases array");
    let case = cases.iter().find(|c| c["id"] == id).expect("seed case");
    let req: PredictRequest = serde_json::from_value(case["request"].clone()).expect("request");
    req.into_scenario().expect("valid request")
}

/// The `ch4.5.1-loaded` case with the given integrator.
fn three_car(solver: SolverKind) -> Scenario {
    let mut s = seed_case("ch4.5.1-loaded");
    s.model.solver = solver;
    s
}

/// The `ch5.4.2-ac` case (MRAC, AC, 4 cars, 90 km/h), on its distance profile or at constant μ.
fn mrac_four_car(profile: &str) -> Scenario {
    let mut s = seed_case("ch5.4.2-ac");
    if profile == "constant_mu_0.2" {
        s.adhesion = ptc_brake::engine::adhesion::Adhesion::Constant(0.2);
    }
    s
}

/// The same with another measurement of y_p than the default (calibrated).
fn mrac_four_car_measured(profile: &str, measurement: ptc_brake::engine::control::Measurement) -> Scenario {
    use ptc_brake::engine::control::MracParams;
    use ptc_brake::engine::scenario::Control;
    let mut s = mrac_four_car(profile);
    s.braking.control = Control::Mrac(MracParams { measurement, ..MracParams::default() });
    s
}

/// With S_T estimated online: statistics only, a run takes seconds.
fn mrac_four_car_estimated(profile: &str) -> Scenario {
    use ptc_brake::engine::control::{Measurement, SlopeEstimator};
    mrac_four_car_measured(profile, Measurement::Estimated(SlopeEstimator::default()))
}

/// 1 locomotive + `vehicles` − 1 loaded wagons, 54 km/h, μ 0.4, DC notch 2.
fn train(vehicles: usize, fidelity: Fidelity) -> Scenario {
    let mut consist = vec![VehicleParams::locomotive_sd90mac()];
    consist.extend(std::iter::repeat_with(VehicleParams::wagon_loaded).take(vehicles - 1));
    let mut s = Scenario::seed_notch(consist, 54.0, 0.4, 2);
    s.model.fidelity = fidelity;
    s
}

fn run(s: &Scenario) {
    let p = predict(black_box(s), &Budget::unlimited()).expect("prediction");
    black_box(p);
}

#[divan::bench(name = "three_car_implicit", sample_count = 30, sample_size = 1)]
fn three_car_implicit(b: Bencher) {
    let s = three_car(SolverKind::Implicit);
    b.bench(|| run(&s));
}

#[divan::bench(name = "three_car_explicit_reference", sample_count = 3, sample_size = 1)]
fn three_car_explicit(b: Bencher) {
    let s = three_car(SolverKind::ExplicitReference);
    b.bench(|| run(&s));
}

#[divan::bench(args = [4, 30, 150], sample_count = 10, sample_size = 1)]
fn full_fidelity(b: Bencher, vehicles: usize) {
    let s = train(vehicles, Fidelity::Full);
    b.bench(|| run(&s));
}

#[divan::bench(args = [150], sample_count = 10, sample_size = 1)]
fn hybrid_fidelity(b: Bencher, vehicles: usize) {
    let s = train(vehicles, Fidelity::Hybrid);
    b.bench(|| run(&s));
}

#[divan::bench(args = [150], sample_count = 10, sample_size = 1)]
fn reduced_fidelity(b: Bencher, vehicles: usize) {
    let s = train(vehicles, Fidelity::Reduced);
    b.bench(|| run(&s));
}

#[divan::bench(args = ["constant_mu_0.2", "ch5.4.2_distance_profile"], sample_count = 10, sample_size = 1)]
fn mrac_four_car_ac(b: Bencher, profile: &str) {
    let s = mrac_four_car(profile);
    b.bench(|| run(&s));
}

/// The baseline of the row above in the same run: the ideal measurement (true F_cr/(μN)).
#[divan::bench(args = ["constant_mu_0.2", "ch5.4.2_distance_profile"], sample_count = 10, sample_size = 1)]
fn mrac_four_car_ac_ideal(b: Bencher, profile: &str) {
    let s = mrac_four_car_measured(profile, ptc_brake::engine::control::Measurement::Ideal);
    b.bench(|| run(&s));
}

/// The DP example (`examples/requests/airbrake-dp-150.json`: 2 + 98 + 1 + 49 vehicles, 80 km/h,
/// μ 0.2, full service + MRAC) at the given fidelity.
fn airbrake_dp(fidelity: Fidelity) -> Scenario {
    let text = include_str!("../examples/requests/airbrake-dp-150.json");
    let req: PredictRequest = serde_json::from_str(text).expect("example");
    let mut s = req.into_scenario().expect("valid example");
    s.model.fidelity = fidelity;
    s
}

/// The 150-vehicle air-braked stop, full and reduced; compare with `full_fidelity(150)` and
/// `reduced_fidelity(150)`, the notch stop, in the same run.
#[divan::bench(args = ["full", "hybrid", "reduced"], sample_count = 3, sample_size = 1)]
fn airbrake_dp_150(b: Bencher, fidelity: &str) {
    let s = airbrake_dp(match fidelity {
        "full" => Fidelity::Full,
        "hybrid" => Fidelity::Hybrid,
        _ => Fidelity::Reduced,
    });
    b.bench(|| run(&s));
}

/// The default stops under both contact laws in one run (issue 24's speed bound): the
/// saturating curve of eq 2.12 as the before, falling friction (the default) as the after.
/// `three_car`: ch4.5.1-loaded; `mrac_four_car`: ch5.4.2-ac at μ 0.2; `airbrake_dp_150`: the
/// DP example at its default fidelity (hybrid). None of them slides. `empties_100` does: the
/// 3 ES44AC + 100 empties of issue 24 at μ 0.08 in full service (`study slide`'s `empties`),
/// every car locked for most of the stop, the cost of a slide, not of the law.
fn by_law(name: &str, law: &str) -> Scenario {
    use ptc_brake::engine::contact::FrictionLaw;
    let mut s = match name {
        "three_car" => three_car(SolverKind::Implicit),
        "mrac_four_car" => mrac_four_car("constant_mu_0.2"),
        "empties_100" => {
            let train = ptc_brake::study::slide::trains().into_iter().find(|t| t.name == "empties").expect("empties");
            let body = ptc_brake::study::slide::request(&train, 0.08, &serde_json::json!({}));
            let req: PredictRequest = serde_json::from_value(body).expect("request");
            req.into_scenario().expect("valid request")
        }
        _ => airbrake_dp(Fidelity::Auto),
    };
    s.model.friction = if law == "saturating" { FrictionLaw::Constant } else { FrictionLaw::default() };
    s
}

#[divan::bench(args = ["three_car", "mrac_four_car", "airbrake_dp_150", "empties_100"], consts = [0, 1], sample_count = 10, sample_size = 1)]
fn contact_law<const FALLING: usize>(b: Bencher, name: &str) {
    let s = by_law(name, if FALLING == 1 { "falling" } else { "saturating" });
    b.bench(|| run(&s));
}

/// One run of each scenario, its solver statistics printed as a Markdown table: all of them
/// for `PTC_BENCH_STATS=1`, else those whose name contains one of the comma-separated words
/// (`PTC_BENCH_STATS=full,mrac_four_car_ac` leaves out the explicit reference and the
/// estimated measurement, which take seconds).
fn print_solver_statistics(select: &str) {
    let scenarios: Vec<(String, Scenario)> = vec![
        ("three_car_implicit".into(), three_car(SolverKind::Implicit)),
        ("three_car_explicit_reference".into(), three_car(SolverKind::ExplicitReference)),
        ("full_fidelity 4".into(), train(4, Fidelity::Full)),
        ("full_fidelity 30".into(), train(30, Fidelity::Full)),
        ("full_fidelity 150".into(), train(150, Fidelity::Full)),
        ("reduced_fidelity 150".into(), train(150, Fidelity::Reduced)),
        ("airbrake_dp_150 full".into(), airbrake_dp(Fidelity::Full)),
        ("airbrake_dp_150 reduced".into(), airbrake_dp(Fidelity::Reduced)),
        ("mrac_four_car_ac constant_mu_0.2".into(), mrac_four_car("constant_mu_0.2")),
        ("mrac_four_car_ac ch5.4.2_distance_profile".into(), mrac_four_car("ch5.4.2_distance_profile")),
        (
            "mrac_four_car_ac_ideal constant_mu_0.2".into(),
            mrac_four_car_measured("constant_mu_0.2", ptc_brake::engine::control::Measurement::Ideal),
        ),
        (
            "mrac_four_car_ac_ideal ch5.4.2_distance_profile".into(),
            mrac_four_car_measured("ch5.4.2_distance_profile", ptc_brake::engine::control::Measurement::Ideal),
        ),
        ("contact_law three_car saturating".into(), by_law("three_car", "saturating")),
        ("contact_law three_car falling".into(), by_law("three_car", "falling")),
        ("contact_law mrac_four_car saturating".into(), by_law("mrac_four_car", "saturating")),
        ("contact_law mrac_four_car falling".into(), by_law("mrac_four_car", "falling")),
        ("contact_law airbrake_dp_150 saturating".into(), by_law("airbrake_dp_150", "saturating")),
        ("contact_law airbrake_dp_150 falling".into(), by_law("airbrake_dp_150", "falling")),
        ("contact_law empties_100 saturating".into(), by_law("empties_100", "saturating")),
        ("contact_law empties_100 falling".into(), by_law("empties_100", "falling")),
        ("mrac_four_car_ac estimated constant_mu_0.2".into(), mrac_four_car_estimated("constant_mu_0.2")),
        (
            "mrac_four_car_ac estimated ch5.4.2_distance_profile".into(),
            mrac_four_car_estimated("ch5.4.2_distance_profile"),
        ),
    ];
    println!("| scenario | method | states | steps | rejected | rhs evals | jacobians | LU factorizations | stopping distance (m) | wall time, this run (ms) |");
    println!("|---|---|---:|---:|---:|---:|---:|---:|---:|---:|");
    let wanted = |name: &str| select == "1" || select.split(',').any(|w| !w.is_empty() && name.contains(w));
    for (name, s) in scenarios.iter().filter(|(name, _)| wanted(name)) {
        match predict(s, &Budget::unlimited()) {
            Ok(p) => {
                let r = &p.solver;
                println!(
                    "| {name} | {} | {} | {} | {} | {} | {} | {} | {} | {:.2} |",
                    r.method,
                    r.states,
                    r.steps,
                    r.rejected_steps,
                    r.rhs_evals,
                    r.jacobian_evals,
                    r.lu_factorizations,
                    p.stopping_distance_m.map(|d| format!("{d:.2}")).unwrap_or_else(|| "did not stop".into()),
                    r.wall_time_ms
                );
            }
            Err(e) => println!("| {name} | error: {e} | | | | | | | | |"),
        }
    }
    // The bench's seed_notch trains use the same defaults as the seed file's requests; say
    // so (or not) rather than assume it.
    let same = three_car(SolverKind::Implicit) == {
        let mut s = train(3, Fidelity::Full);
        s.model.solver = SolverKind::Implicit;
        s
    };
    println!("\nseed_notch(3 vehicles) equals the ch4.5.1-loaded request's scenario: {same}\n");
}

fn main() {
    // Statistics only when asked for: `cargo bench` passes `--bench`, and divan's own
    // filters still apply to the timings.
    if let Some(select) = std::env::var_os("PTC_BENCH_STATS") {
        print_solver_statistics(&select.to_string_lossy());
    }
    divan::main();
}
