//! Integrators for the train's equations of motion (physics.md §9).
//!
//! The state is split as `y = [p; u]`: positions `p` whose rates are other states
//! (`dp_j/dt = u[rate(j)]`, exactly), and the rest `u` (velocities, wheel spins, controller and
//! audit states) whose rates the model computes. The implicit method exploits the split: its
//! Newton-like matrix `I − hγJ` is reduced to the half-size Schur complement
//! `S = I − hγ·∂G/∂u − (hγ)²·∂G/∂p·P` before the sparse LU.

pub mod explicit;
pub mod rosenbrock;
pub mod sparse_lu;
pub(crate) mod step_control;

use std::time::Instant;

/// Sparse Jacobian of the model's `u` rates, in triplets. The model writes the same sequence
/// of entries on every call (values may be zero); the first call records the pattern.
#[derive(Clone, Debug, Default)]
pub struct Jacobian {
    /// Row (index into `u`).
    pub rows: Vec<u32>,
    /// Column (index into the whole state `y`).
    pub cols: Vec<u32>,
    /// Values, summed when a (row, col) repeats.
    pub vals: Vec<f64>,
    cursor: usize,
    recorded: bool,
}

impl Jacobian {
    /// Starts a new evaluation: values are overwritten in the recorded order. They are not
    /// cleared first: every entry of the pattern is written again by `add` (the count is
    /// checked in `finish`), so clearing would only cost a pass over the array per step.
    pub fn begin(&mut self) {
        self.cursor = 0;
    }

    /// Ends an evaluation; the first one fixes the pattern.
    pub fn finish(&mut self) {
        if !self.recorded {
            self.recorded = true;
        }
        debug_assert_eq!(self.cursor, self.vals.len(), "Jacobian entry count changed between calls");
    }

    /// Adds `v` at (row of u, column of y).
    #[inline]
    pub fn add(&mut self, row: usize, col: usize, v: f64) {
        if self.recorded {
            debug_assert_eq!((self.rows[self.cursor] as usize, self.cols[self.cursor] as usize), (row, col));
            self.vals[self.cursor] = v;
            self.cursor += 1;
        } else {
            self.record(row, col, v);
        }
    }

    /// Adds `c·d` at (row of u, column of y) for each `(column, d)` of `partials`, in order:
    /// [`Self::add`] for a run of entries, with the storage checked once for the run.
    #[inline]
    pub fn add_scaled(&mut self, row: usize, c: f64, partials: &[(usize, f64)]) {
        if !self.recorded {
            for &(col, d) in partials {
                self.record(row, col, c * d);
            }
            return;
        }
        let start = self.cursor;
        let end = start + partials.len();
        for (k, (v, &(col, d))) in self.vals[start..end].iter_mut().zip(partials).enumerate() {
            debug_assert_eq!((self.rows[start + k] as usize, self.cols[start + k] as usize), (row, col));
            *v = c * d;
        }
        self.cursor = end;
    }

    /// Takes the entries of `other`, an evaluation of the same system at the same point, as
    /// this evaluation's (between [`Self::begin`] and [`Self::finish`]): the same sequence of
    /// entries, so the same pattern, copied rather than evaluated again.
    pub fn copy_entries_from(&mut self, other: &Jacobian) {
        if self.recorded {
            debug_assert!(self.rows == other.rows && self.cols == other.cols, "another pattern");
            self.vals.copy_from_slice(&other.vals);
        } else {
            self.rows.clone_from(&other.rows);
            self.cols.clone_from(&other.cols);
            self.vals.clone_from(&other.vals);
        }
        self.cursor = self.vals.len();
    }

    /// The first evaluation's [`Self::add`]: kept out of line, since every other call takes
    /// the recorded branch and the pushes would otherwise be inlined at each of them.
    #[cold]
    #[inline(never)]
    fn record(&mut self, row: usize, col: usize, v: f64) {
        self.rows.push(row as u32);
        self.cols.push(col as u32);
        self.vals.push(v);
        self.cursor += 1;
    }
}

/// A first-order system in the split form described in the module documentation.
pub trait System {
    /// Number of position states (the first block of y).
    fn n_pos(&self) -> usize;
    /// Number of states in all.
    fn n(&self) -> usize;
    /// For each position j, the index within u of its rate.
    fn rate_index(&self) -> &[usize];
    /// Rates of the u block at (t, y); with `jac`, also ∂(du/dt)/∂y.
    fn eval(&self, t: f64, y: &[f64], dudt: &mut [f64], jac: Option<&mut Jacobian>);
    /// [`System::eval`] at the end of a step being tried, where an accepted step's observation
    /// will be read. A model may keep what this pass computes so that observing the same
    /// (t, y) afterwards costs no second evaluation; by default it is `eval`.
    fn eval_at_step_end(&self, t: f64, y: &[f64], dudt: &mut [f64], jac: Option<&mut Jacobian>) {
        self.eval(t, y, dudt, jac)
    }
    /// A fill-reducing elimination order of the u block (a permutation of 0..n−n_pos).
    fn elimination_order(&self) -> Vec<usize>;
    /// Absolute tolerance per state.
    fn atol(&self) -> Vec<f64>;
    /// Times at which the rates are not smooth, for the integrator to land on.
    fn time_breakpoints(&self) -> Vec<f64>;
    /// Whether the rates depend on time explicitly anywhere in (t0, t1).
    fn depends_on_time(&self, t0: f64, t1: f64) -> bool;

    /// The earliest time in (t, t + h] at which the state is predicted to cross a surface where
    /// the rates jump (an axle reaching a μ step along the track), from the state and its
    /// derivative. The integrator lands its step there.
    fn next_state_event(&self, _t: f64, _y: &[f64], _dydt: &[f64], _h: f64) -> Option<f64> {
        None
    }

    /// After landing on a predicted state event, moves the state onto the surface it was
    /// predicted to reach (by far less than the tolerances), so the jump falls exactly between
    /// this step and the next.
    fn snap_to_event(&self, _y: &mut [f64]) {}

    /// Full derivative dy/dt.
    fn rhs(&self, t: f64, y: &[f64], dydt: &mut [f64]) {
        let np = self.n_pos();
        let (dp, du) = dydt.split_at_mut(np);
        for (j, &r) in self.rate_index().iter().enumerate() {
            dp[j] = y[np + r];
        }
        self.eval(t, y, du, None);
    }
}

/// The state inside a step just accepted, computed without touching the integration path.
pub(crate) trait Resample {
    /// Writes the state at t in (t0, t1] into `out`.
    fn state_at(&mut self, t: f64, out: &mut [f64]);
}

/// One accepted step, for observers: the end points with their derivatives, enough for a
/// cubic Hermite interpolant, and [`StepView::state_at`] for an accurate state inside it.
pub struct StepView<'a> {
    /// Start time (s).
    pub t0: f64,
    /// End time (s).
    pub t1: f64,
    /// State at t0.
    pub y0: &'a [f64],
    /// Derivative at t0.
    pub f0: &'a [f64],
    /// State at t1.
    pub y1: &'a [f64],
    /// Derivative at t1 (left limit at a breakpoint).
    pub f1: &'a [f64],
    /// Whether t1 is a time breakpoint: the model's inputs jump there, and what the state
    /// means at t1 depends on the side.
    pub landed: bool,
    resample: &'a mut dyn Resample,
}

impl StepView<'_> {
    /// The state at t in (t0, t1] by a fresh step of the integrator from (t0, y0): as accurate
    /// as the accepted step, also for the fast wheel-spin and creep states that the cubic
    /// interpolant does not follow. The integration path is left as it is, so what an
    /// observer samples cannot change what the integrator computes.
    pub fn state_at(&mut self, t: f64, out: &mut [f64]) {
        self.resample.state_at(t, out);
    }

    /// Cubic Hermite interpolation of component `i` at time t in [t0, t1].
    pub fn interp(&self, i: usize, t: f64) -> f64 {
        hermite(self.t0, self.t1, self.y0[i], self.f0[i], self.y1[i], self.f1[i], t)
    }
}

/// Cubic Hermite interpolation on [t0, t1].
pub fn hermite(t0: f64, t1: f64, y0: f64, f0: f64, y1: f64, f1: f64, t: f64) -> f64 {
    let h = t1 - t0;
    if h <= 0.0 {
        return y1;
    }
    let s = (t - t0) / h;
    let h00 = (1.0 + 2.0 * s) * (1.0 - s) * (1.0 - s);
    let h10 = s * (1.0 - s) * (1.0 - s);
    let h01 = s * s * (3.0 - 2.0 * s);
    let h11 = s * s * (s - 1.0);
    h00 * y0 + h10 * h * f0 + h01 * y1 + h11 * h * f1
}

/// Whether to go on after a step.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Flow {
    /// Keep integrating.
    Continue,
    /// Keep integrating, but the system's rates at the step's end are no longer the ones the
    /// step ended with: a discrete state of the model switched there (a lumped axle locked or
    /// spun up). The next step starts from rates (and a Jacobian) formed again, as after a
    /// breakpoint.
    Changed,
    /// The observer has what it needs.
    Stop,
}

/// Work done by an integration run.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Stats {
    /// Accepted steps.
    pub steps: usize,
    /// Rejected steps.
    pub rejected_steps: usize,
    /// Right-hand-side evaluations.
    pub rhs_evals: usize,
    /// Jacobian evaluations.
    pub jacobian_evals: usize,
    /// LU factorizations.
    pub lu_factorizations: usize,
}

/// Why an integration failed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SolveError {
    /// The wall-time budget ran out.
    #[error("wall-time budget exhausted after {steps} steps at t = {t_s:.3} s")]
    Budget {
        /// Steps taken.
        steps: usize,
        /// Simulated time reached (s).
        t_s: f64,
    },
    /// The step size collapsed or the state stopped being finite.
    #[error("integration failed at t = {t_s:.6} s: {reason}")]
    Failed {
        /// Simulated time reached (s).
        t_s: f64,
        /// What went wrong.
        reason: Failure,
    },
    /// Too many steps.
    #[error("step limit of {limit} reached at t = {t_s:.3} s")]
    StepLimit {
        /// The limit.
        limit: usize,
        /// Simulated time reached (s).
        t_s: f64,
    },
}

/// What made an integration fail at a time ([`SolveError::Failed`]).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum Failure {
    /// The step size fell below what the time's rounding resolves.
    #[error("step size {h:e} underflow")]
    Underflow {
        /// The step size (s).
        h: f64,
    },
    /// The implicit method's factorization met a zero or non-finite pivot.
    #[error(transparent)]
    Factorization(#[from] sparse_lu::PivotError),
}

/// Integration settings shared by both methods.
#[derive(Clone, Debug)]
pub struct Settings {
    /// Relative tolerance.
    pub rtol: f64,
    /// Give up at this simulated time (s).
    pub t_end: f64,
    /// Largest step (s).
    pub h_max: f64,
    /// Largest number of accepted plus rejected steps.
    pub max_steps: usize,
    /// Wall-clock deadline and cancellation.
    pub deadline: Option<Deadline>,
}

/// When an integration gives up with [`SolveError::Budget`]: past a wall-clock instant, or once
/// its caller has cancelled it (the answer is no longer wanted).
#[derive(Clone, Debug, Default)]
pub struct Deadline {
    /// Give up after this instant.
    pub at: Option<Instant>,
    /// Give up once this is set.
    pub cancelled: std::sync::Arc<std::sync::atomic::AtomicBool>,
}

impl Deadline {
    /// Whether the integration must stop now.
    pub fn passed(&self) -> bool {
        self.is_cancelled() || self.at.is_some_and(|d| Instant::now() >= d)
    }

    /// Whether the caller has cancelled it.
    pub fn is_cancelled(&self) -> bool {
        self.cancelled.load(std::sync::atomic::Ordering::Relaxed)
    }
}

/// Weighted max-norm of an error estimate.
pub(crate) fn error_norm(err: &[f64], y0: &[f64], y1: &[f64], atol: &[f64], rtol: f64) -> f64 {
    let n = err.len();
    let mut m: f64 = 0.0;
    for (((&err_i, &atol_i), &y0_i), &y1_i) in err.iter().zip(&atol[..n]).zip(&y0[..n]).zip(&y1[..n]) {
        let sc = atol_i + rtol * y0_i.abs().max(y1_i.abs());
        let e = (err_i / sc).abs();
        if e.is_nan() {
            return f64::INFINITY;
        }
        m = m.max(e);
    }
    m
}

/// The model's breakpoints after `t0`, sorted and deduplicated.
pub(crate) fn sorted_breakpoints(sys: &dyn System, t0: f64) -> Vec<f64> {
    let mut b: Vec<f64> = sys.time_breakpoints().into_iter().filter(|&x| x > t0 && x.is_finite()).collect();
    b.sort_by(f64::total_cmp);
    b.dedup_by(|a, b| (*a - *b).abs() < 1e-12);
    b
}
