//! The integrators on problems with exact answers: exponential decay, a harmonic
//! oscillator and a stiff linear system, each through the split form `y = [p; u]` the train
//! models use. Every accepted step end, and the samples `StepView::state_at` gives inside
//! the steps, is held to the exact solution. The step counts are a snapshot
//! (`tests/data/solver-problems.json`): a change of the step-size control shows in review.
//! Regenerate deliberately with `UPDATE_SNAPSHOTS=1 cargo test --release --test solver_problems`.

mod common;

use common::snapshot;
use ptc_brake::engine::solver::{explicit, rosenbrock, Flow, Jacobian, Settings, SolveError, Stats, StepView, System};
use serde_json::{json, Value};

/// A linear system `du/dt = M·y` over the whole state, with `p` positions whose rates are the
/// first `p` entries of u, and its exact solution.
struct Linear {
    name: &'static str,
    n_pos: usize,
    /// Rows of M (one per u entry), over the columns of y.
    m: Vec<Vec<f64>>,
    rate: Vec<usize>,
    y0: Vec<f64>,
    exact: fn(f64) -> Vec<f64>,
    t_end: f64,
    atol: f64,
}

impl System for Linear {
    fn n_pos(&self) -> usize {
        self.n_pos
    }
    fn n(&self) -> usize {
        self.y0.len()
    }
    fn rate_index(&self) -> &[usize] {
        &self.rate
    }
    fn eval(&self, _t: f64, y: &[f64], dudt: &mut [f64], jac: Option<&mut Jacobian>) {
        for (r, row) in self.m.iter().enumerate() {
            dudt[r] = row.iter().zip(y).map(|(a, x)| a * x).sum();
        }
        if let Some(j) = jac {
            for (r, row) in self.m.iter().enumerate() {
                for (c, &a) in row.iter().enumerate() {
                    j.add(r, c, a);
                }
            }
        }
    }
    fn elimination_order(&self) -> Vec<usize> {
        (0..self.m.len()).collect()
    }
    fn atol(&self) -> Vec<f64> {
        vec![self.atol; self.n()]
    }
    fn time_breakpoints(&self) -> Vec<f64> {
        Vec::new()
    }
    fn depends_on_time(&self, _t0: f64, _t1: f64) -> bool {
        false
    }
}

/// Exponential decay y' = −2y, y(0) = 1: y = e^(−2t).
fn decay() -> Linear {
    Linear {
        name: "decay",
        n_pos: 0,
        m: vec![vec![-2.0]],
        rate: vec![],
        y0: vec![1.0],
        exact: |t| vec![(-2.0 * t).exp()],
        t_end: 5.0,
        atol: 1e-10,
    }
}

/// Harmonic oscillator x'' = −ω²x, ω = 2π, x(0) = 1: x = cos ωt, ẋ = −ω sin ωt, two periods.
fn oscillator() -> Linear {
    let w2 = (2.0 * std::f64::consts::PI).powi(2);
    Linear {
        name: "oscillator",
        n_pos: 1,
        m: vec![vec![-w2, 0.0]],
        rate: vec![0],
        y0: vec![1.0, 0.0],
        exact: |t| {
            let w = 2.0 * std::f64::consts::PI;
            vec![(w * t).cos(), -w * (w * t).sin()]
        },
        t_end: 2.0,
        atol: 1e-10,
    }
}

/// Stiff linear system with eigenvalues −1000 and −1: y₁' = −1000y₁ + y₂, y₂' = −y₂,
/// y(0) = (1, 1): y₂ = e^(−t), y₁ = (1 − 1/999)e^(−1000t) + e^(−t)/999.
fn stiff() -> Linear {
    Linear {
        name: "stiff",
        n_pos: 0,
        m: vec![vec![-1000.0, 1.0], vec![0.0, -1.0]],
        rate: vec![],
        y0: vec![1.0, 1.0],
        exact: |t| vec![(1.0 - 1.0 / 999.0) * (-1000.0 * t).exp() + (-t).exp() / 999.0, (-t).exp()],
        t_end: 10.0,
        atol: 1e-10,
    }
}

type Integrator =
    fn(&dyn System, f64, &[f64], &Settings, &mut dyn FnMut(&mut StepView) -> Flow) -> Result<Stats, SolveError>;

/// Integrates a problem; returns the statistics, the largest error at step ends and inside
/// steps (at their midpoints, by `state_at`), each relative to max(|exact|, 1), and the end time.
fn solve(p: &Linear, integrate: Integrator, rtol: f64, h_max: f64) -> (Stats, f64, f64, f64) {
    let settings = Settings { rtol, t_end: p.t_end, h_max, max_steps: 1_000_000, deadline: None };
    let (mut at_ends, mut inside, mut t_last) = (0.0f64, 0.0f64, 0.0);
    let mut mid = vec![0.0; p.n()];
    let err = |y: &[f64], t: f64| {
        let e = (p.exact)(t);
        y.iter().zip(&e).map(|(a, b)| (a - b).abs() / b.abs().max(1.0)).fold(0.0, f64::max)
    };
    let stats = integrate(p, 0.0, &p.y0, &settings, &mut |v: &mut StepView| {
        at_ends = at_ends.max(err(v.y1, v.t1));
        let tm = 0.5 * (v.t0 + v.t1);
        v.state_at(tm, &mut mid);
        inside = inside.max(err(&mid, tm));
        t_last = v.t1;
        Flow::Continue
    })
    .expect("integrates");
    (stats, at_ends, inside, t_last)
}

/// Each problem, integrator and the bound its global error is held to, with the reason.
fn cases() -> Vec<(Linear, &'static str, Integrator, f64, f64, f64)> {
    // (problem, method, integrator, rtol, h_max, bound on the relative global error)
    vec![
        // Decay is contractive: each step's local error (held near rtol by the error control)
        // decays with the solution, so the global error stays a few rtol. Measured 8.1e-6 for
        // the second-order Rosenbrock method (409 steps), 8.7e-8 for DOPRI5, whose error
        // estimate is of its fourth-order solution while it advances with the fifth.
        (decay(), "rosenbrock23", rosenbrock::integrate as Integrator, 1e-6, 1.0, 2e-5),
        (decay(), "dopri5", explicit::integrate, 1e-6, 1.0, 1e-6),
        // The oscillator is not contractive: local errors add up over the steps as a phase
        // drift, so the bound grows with the step count. Measured 9.6e-4 (846 steps) and
        // 3.4e-6 (75 steps); held to 3e-3 and 1e-5.
        (oscillator(), "rosenbrock23", rosenbrock::integrate, 1e-6, 1.0, 3e-3),
        (oscillator(), "dopri5", explicit::integrate, 1e-6, 1.0, 1e-5),
        // Stiff: once the fast mode has died out the error is the slow mode's, contractive
        // like the decay; L-stability keeps the implicit method's fast mode damped at steps far
        // beyond 1/1000 s. Measured 8.2e-6 and 9.1e-8.
        (stiff(), "rosenbrock23", rosenbrock::integrate, 1e-6, 1.0, 2e-5),
        (stiff(), "dopri5", explicit::integrate, 1e-6, 1.0, 1e-6),
    ]
}

#[test]
fn integrators_meet_exact_solutions_and_their_step_counts_are_the_snapshot() {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/data/solver-problems.json");
    let mut now = serde_json::Map::new();
    for (p, method, integrate, rtol, h_max, bound) in cases() {
        let (stats, at_ends, inside, t_last) = solve(&p, integrate, rtol, h_max);
        println!(
            "{} {method}: {} steps, {} rejected, error {at_ends:.2e} at step ends, {inside:.2e} inside",
            p.name, stats.steps, stats.rejected_steps
        );
        assert!((t_last - p.t_end).abs() < 1e-9, "{} {method}: ended at {t_last}", p.name);
        assert!(at_ends <= bound, "{} {method}: error {at_ends:e} at step ends above {bound:e}", p.name);
        // A sample inside a step is a step of its own from the step's start: as accurate.
        assert!(inside <= bound, "{} {method}: error {inside:e} inside steps above {bound:e}", p.name);
        now.insert(
            format!("{} {method}", p.name),
            json!({"steps": stats.steps, "rejected_steps": stats.rejected_steps, "rhs_evals": stats.rhs_evals}),
        );
    }
    let now = Value::Object(now);
    let Some(before) = snapshot(path, &now) else { return };
    assert_eq!(now, before, "step counts changed; if intended, regenerate the snapshot");
}

/// y' = y²·cos t, y(0) = 1/2: y = 1/(2 − sin t). Nonlinear and time-dependent, so a fixed-step
/// run exercises the order conditions a linear problem cannot (products of Jacobians with
/// Hessian terms) and the ∂f/∂t weights γ_i.
struct Riccati;

impl System for Riccati {
    fn n_pos(&self) -> usize {
        0
    }
    fn n(&self) -> usize {
        1
    }
    fn rate_index(&self) -> &[usize] {
        &[]
    }
    fn eval(&self, t: f64, y: &[f64], dudt: &mut [f64], jac: Option<&mut Jacobian>) {
        dudt[0] = y[0] * y[0] * t.cos();
        if let Some(j) = jac {
            j.add(0, 0, 2.0 * y[0] * t.cos());
        }
    }
    fn elimination_order(&self) -> Vec<usize> {
        vec![0]
    }
    fn atol(&self) -> Vec<f64> {
        vec![1.0]
    }
    fn time_breakpoints(&self) -> Vec<f64> {
        Vec::new()
    }
    fn depends_on_time(&self, _t0: f64, _t1: f64) -> bool {
        true
    }
}

/// The error at t = 3 s after steps of h (the error control opened wide, so every step is
/// accepted and the steps are h but for the first few from the 1 ms start).
fn fixed_step_error(sys: &dyn System, y0: &[f64], exact: f64, integrate: Integrator, h: f64) -> f64 {
    let settings = Settings { rtol: 1e6, t_end: 3.0, h_max: h, max_steps: 1_000_000, deadline: None };
    let mut y_end = f64::NAN;
    integrate(sys, 0.0, y0, &settings, &mut |v: &mut StepView| {
        y_end = v.y1[v.y1.len() - 1];
        Flow::Continue
    })
    .expect("integrates");
    (y_end - exact).abs()
}

#[test]
fn the_implicit_method_converges_with_its_published_order() {
    // The observed order log2(e(h)/e(h/2)) on the nonlinear Riccati problem and, through the
    // split form with a position, on the oscillator: a wrong coefficient in a tableau drops it
    // to 1 or below. At least the published order is required.
    let riccati_exact = 1.0 / (2.0 - 3.0f64.sin());
    // The oscillator's own absolute tolerance would reject steps near its zero crossings.
    let osc = Linear { atol: 1e6, ..oscillator() };
    let osc_exact = (osc.exact)(3.0)[1];
    // The steps are large enough for the truncation error to stand well above the rounding
    // of the forward-difference ∂f/∂t (about 1e-7 of the rate per step).
    let (name, integrate, order) = ("rosenbrock23", rosenbrock::integrate as Integrator, 2.0);
    for (problem, sys, y0, exact, h) in [
        ("riccati", &Riccati as &dyn System, vec![0.5], riccati_exact, 0.05),
        ("oscillator", &osc as &dyn System, osc.y0.clone(), osc_exact, 0.01),
    ] {
        let errors: Vec<f64> = (0..3).map(|k| fixed_step_error(sys, &y0, exact, integrate, h / 2f64.powi(k))).collect();
        let orders: Vec<f64> = errors.windows(2).map(|w| (w[0] / w[1]).log2()).collect();
        println!("{name} on {problem}: errors {errors:?}, observed orders {orders:.2?}");
        for p in orders {
            assert!(p > order - 0.35, "{name} on {problem}: observed order {p:.2}, published {order}");
        }
    }
}

#[test]
fn on_the_stiff_problem_the_explicit_method_is_held_by_stability_the_implicit_one_by_accuracy() {
    // Once the fast mode has died out the explicit method still needs |hλ| ≲ 3.3 with
    // λ = −1000, about 3,000 steps over 10 s whatever the tolerance; the L-stable implicit
    // method's steps are set by the slow mode's accuracy, so they fall as the tolerance opens.
    let steps = |integrate: Integrator, rtol: f64| solve(&stiff(), integrate, rtol, 1.0).0.steps;
    let (imp_tight, imp_loose) = (steps(rosenbrock::integrate, 1e-6), steps(rosenbrock::integrate, 1e-3));
    let (exp_tight, exp_loose) = (steps(explicit::integrate, 1e-6), steps(explicit::integrate, 1e-3));
    println!("stiff steps at rtol 1e-6 and 1e-3: implicit {imp_tight}, {imp_loose}; explicit {exp_tight}, {exp_loose}");
    assert!(exp_loose as f64 > 0.8 * exp_tight as f64 && exp_loose > 2500, "explicit {exp_tight}, {exp_loose}");
    assert!(imp_loose * 5 < imp_tight, "implicit {imp_tight}, {imp_loose}");
    assert!(imp_loose * 20 < exp_loose, "implicit {imp_loose}, explicit {exp_loose} at rtol 1e-3");
}
