//! The linearly implicit Rosenbrock pair of Shampine & Reichelt (the MATLAB `ode23s`) on the
//! Schur-reduced sparse LU, one Jacobian and one LU per step: order 2 with an order-3 error
//! estimate, L-stable, three solves, the last stage's rate reused as the next step's first
//! (FSAL). (RODAS4, measured against it on the train models, took fewer steps but more work;
//! BENCHMARKS.md records that, and git the code.)

use super::sparse_lu::{PivotError, SparseLu};
use super::step_control::{
    left_of_end, StepControl, BREAKPOINT_PASSED_S, FIRST_STEP_ROS23_S, LANDING_SHARE_ROS23, UNDERFLOW_ROS23,
};
use super::{
    error_norm, hermite, sorted_breakpoints, Failure, Flow, Jacobian, Resample, Settings, SolveError, Stats, StepView,
    System,
};

const D: f64 = 0.292_893_218_813_452_4; // 1/(2 + √2)
const E32: f64 = 7.414_213_562_373_095; // 6 + √2

/// The name reported in a prediction's solver statistics.
pub const NAME: &str = "rosenbrock23";

/// Marks a triplet whose column is a position: it enters S times (hγ)² through P, the others
/// times hγ.
const POS_BIT: u32 = 1 << 31;

/// Reusable buffers and the symbolic factorization for one system.
///
/// Everything that depends only on the Jacobian's pattern is laid out once here, so that a
/// step's assembly, factorization and solves run over compact precomputed index arrays. Each
/// stored value is computed by the same operations in the same order as a plain assembly would
/// (the triplets subtracted in recorded order from a cleared matrix with a unit diagonal), so
/// the layout changes the cost, never a bit of the result (tests/solver_bits.rs).
struct Work {
    lu: SparseLu,
    /// For each stored entry of S: its value before the Jacobian's terms (1 on the diagonal).
    assembly_init: Vec<f64>,
    /// For each Jacobian triplet, the entry of S it lands in, with `POS_BIT` set for a
    /// position column.
    target: Vec<u32>,
    /// The u-block row of each row of S in the elimination order.
    order: Vec<usize>,
    /// The Gp block (position columns) by row of S in the elimination order, each row's
    /// triplets in recorded order: row i's entries are `gp_ptr[i]..gp_ptr[i + 1]`.
    gp_ptr: Vec<u32>,
    /// Triplet index of each Gp entry.
    gp_src: Vec<u32>,
    /// hγ times each Gp entry, refreshed with each factorization, with the entry's position
    /// column: side by side, so the solve reads one array per row.
    gp: Vec<(f64, u32)>,
    /// The hγ of the current factorization.
    hd: f64,
    /// The right-hand side and solution in the elimination order.
    x: Vec<f64>,
    jac: Jacobian,
}

impl Work {
    fn new(sys: &dyn System, jac: Jacobian) -> Self {
        let np = sys.n_pos();
        let nu = sys.n() - np;
        let rate = sys.rate_index();
        let map = |c: usize| if c < np { rate[c] } else { c - np };
        let entries = jac.rows.iter().zip(&jac.cols).map(|(&r, &c)| (r as usize, map(c as usize)));
        let order = sys.elimination_order();
        let lu = SparseLu::new(nu, entries.chain((0..nu).map(|i| (i, i))), &order);
        assert!(lu.nnz() < POS_BIT as usize, "the factor's pattern must leave the flag bit free");
        let mut assembly_init = vec![0.0; lu.nnz()];
        for i in 0..nu {
            assembly_init[lu.index_of(i, i).expect("the diagonal is in the pattern")] = 1.0;
        }
        let target = jac
            .rows
            .iter()
            .zip(&jac.cols)
            .map(|(&r, &c)| {
                let p = lu.index_of(r as usize, map(c as usize)).expect("every triplet is in the pattern");
                p as u32 | if (c as usize) < np { POS_BIT } else { 0 }
            })
            .collect();
        let iperm = lu.iperm();
        let mut gp_rows: Vec<Vec<u32>> = vec![Vec::new(); nu];
        for k in 0..jac.cols.len() {
            if (jac.cols[k] as usize) < np {
                gp_rows[iperm[jac.rows[k] as usize]].push(k as u32);
            }
        }
        let mut gp_ptr = vec![0u32];
        let mut gp_src = Vec::new();
        for row in &gp_rows {
            gp_src.extend_from_slice(row);
            gp_ptr.push(gp_src.len() as u32);
        }
        let gp = gp_src.iter().map(|&k| (0.0, jac.cols[k as usize])).collect();
        Self { lu, assembly_init, target, order, gp_ptr, gp_src, gp, hd: 0.0, x: vec![0.0; nu], jac }
    }

    /// Assembles and factors S = I − hd·Gu − (hd)²·Gp·P.
    fn factor(&mut self, hd: f64) -> Result<(), PivotError> {
        let jv = &self.jac.vals;
        let scales = [hd, hd * hd];
        let vals = self.lu.values_mut();
        vals.copy_from_slice(&self.assembly_init);
        for (&t, &j) in self.target.iter().zip(jv) {
            vals[(t & !POS_BIT) as usize] -= scales[(t >> 31) as usize] * j;
        }
        for (g, &k) in self.gp.iter_mut().zip(&self.gp_src) {
            g.0 = hd * jv[k as usize];
        }
        self.hd = hd;
        self.lu.factor()
    }

    /// Solves (I − hd·J) x = r in place for the full state, r = [rp; ru], with the hd of the
    /// last factorization.
    fn solve(&mut self, np: usize, rate: &[usize], r: &mut [f64]) {
        let (rp, ru) = r.split_at_mut(np);
        // x = P·(ru + hd · Gp · rp), row by row in the elimination order.
        for (xi, (ptr, &row)) in self.x.iter_mut().zip(self.gp_ptr.windows(2).zip(&self.order)) {
            let mut acc = ru[row];
            for &(g, c) in &self.gp[ptr[0] as usize..ptr[1] as usize] {
                acc += g * rp[c as usize];
            }
            *xi = acc;
        }
        self.lu.solve_permuted(&mut self.x);
        for (u, &k) in ru.iter_mut().zip(self.lu.iperm()) {
            *u = self.x[k];
        }
        let hd = self.hd;
        for (p, &ri) in rp.iter_mut().zip(rate) {
            *p += hd * ru[ri];
        }
    }
}

/// The stage vectors of one step.
struct Stages {
    k1: Vec<f64>,
    k2: Vec<f64>,
    k3: Vec<f64>,
    f1: Vec<f64>,
    tv: Vec<f64>,
    ytmp: Vec<f64>,
    err: Vec<f64>,
}

impl Stages {
    fn new(n: usize) -> Self {
        let v = || vec![0.0; n];
        Self { k1: v(), k2: v(), k3: v(), f1: v(), tv: v(), ytmp: v(), err: v() }
    }
}

/// The system with its split and the factorization: what a step needs besides its vectors.
struct Method<'a> {
    sys: &'a dyn System,
    np: usize,
    rate: Vec<usize>,
    atol: Vec<f64>,
    rtol: f64,
    work: Work,
}

/// Where a step starts and how long it is.
#[derive(Clone, Copy)]
struct StepStart<'a> {
    t: f64,
    y: &'a [f64],
    /// f(t, y).
    f0: &'a [f64],
    h: f64,
    /// Whether t + h is a breakpoint or state event: the end is evaluated on its left side.
    landing: bool,
}

/// dy/dt at (t, y), with ∂(du/dt)/∂y into `jac` when given.
fn eval_full(sys: &dyn System, rate: &[usize], t: f64, y: &[f64], out: &mut [f64], jac: Option<&mut Jacobian>) {
    sys.eval(t, y, position_rates(rate, y, out), jac);
}

/// [`eval_full`] through [`System::eval_at_step_end`]: at a step's end (or a landing's left
/// limit), where the observer reads an accepted step.
fn eval_full_at_end(sys: &dyn System, rate: &[usize], t: f64, y: &[f64], out: &mut [f64], jac: Option<&mut Jacobian>) {
    sys.eval_at_step_end(t, y, position_rates(rate, y, out), jac);
}

/// Writes the positions' rates (states of y) into the first block of `out`; the u block, left
/// for the model's rates.
fn position_rates<'o>(rate: &[usize], y: &[f64], out: &'o mut [f64]) -> &'o mut [f64] {
    let np = rate.len();
    let (dp, du) = out.split_at_mut(np);
    for (j, &r) in rate.iter().enumerate() {
        dp[j] = y[np + r];
    }
    du
}

impl Method<'_> {
    fn eval_full(&self, t: f64, y: &[f64], out: &mut [f64], jac: Option<&mut Jacobian>) {
        eval_full(self.sys, &self.rate, t, y, out, jac);
    }

    /// T = ∂f/∂t at (t, y) into `tv` by a forward difference, where the model depends on time;
    /// whether it does.
    fn time_derivative(&self, t: f64, y: &[f64], f0: &[f64], h: f64, tv: &mut [f64], stats: &mut Stats) -> bool {
        let time_dep = self.sys.depends_on_time(t, t + h);
        if time_dep {
            let dt = 1e-7 * h.max(1e-6);
            self.eval_full(t + dt, y, tv, None);
            stats.rhs_evals += 1;
            for (d, f) in tv.iter_mut().zip(f0) {
                *d = (*d - f) / dt;
            }
        }
        time_dep
    }

    /// One step `at` using the Jacobian in `work`: the new state into `ynew`, the rate there
    /// into `f2` (FSAL; the left limit when landing), and with `jac_end` the Jacobian there
    /// from the same pass (the factorization is done by then, so the evaluation of the last
    /// stage can also be the next step's Jacobian pass). Returns the weighted error norm.
    fn step(
        &mut self,
        st: &mut Stages,
        at: &StepStart,
        ynew: &mut [f64],
        f2: &mut [f64],
        jac_end: Option<&mut Jacobian>,
        stats: &mut Stats,
    ) -> Result<f64, SolveError> {
        let StepStart { t, y, f0, h, landing } = *at;
        let n = y.len();
        let hd = h * D;
        if let Err(e) = self.work.factor(hd) {
            return Err(SolveError::Failed { t_s: t, reason: e.into() });
        }
        stats.lu_factorizations += 1;
        let Stages { k1, k2, k3, f1, tv, ytmp, err } = st;
        let time_dep = self.time_derivative(t, y, f0, h, tv, stats);
        // The element-wise loops run over zipped slices cut to n: without a bounds check per
        // operand they vectorize, and each element is still the same expression.
        let (y, f0) = (&y[..n], &f0[..n]);
        // k1 = W⁻¹(F0 + hd·T)
        for ((k, &f), &d) in k1[..n].iter_mut().zip(f0).zip(&tv[..n]) {
            *k = f + if time_dep { hd * d } else { 0.0 };
        }
        self.work.solve(self.np, &self.rate, k1);
        // F1 = f(t + h/2, y + h/2·k1); k2 = W⁻¹(F1 − k1) + k1
        for ((yt, &yi), &k) in ytmp[..n].iter_mut().zip(y).zip(&k1[..n]) {
            *yt = yi + 0.5 * h * k;
        }
        self.eval_full(t + 0.5 * h, ytmp, f1, None);
        for ((k, &f), &k1i) in k2[..n].iter_mut().zip(&f1[..n]).zip(&k1[..n]) {
            *k = f - k1i;
        }
        self.work.solve(self.np, &self.rate, k2);
        for (((k, &k1i), yn), &yi) in k2[..n].iter_mut().zip(&k1[..n]).zip(&mut ynew[..n]).zip(y) {
            *k += k1i;
            *yn = yi + h * *k;
        }
        // F2 at the end; at a breakpoint take the left limit so the estimate sees one segment.
        // This is the point the observer reads if the step is accepted: off a landing its end,
        // on one the left limit, which it reads first (its own time for it, a share of the
        // step before the end, has these bits wherever t + h lands exactly on the breakpoint;
        // where not, the observer evaluates there itself).
        if landing {
            eval_full_at_end(self.sys, &self.rate, left_of_end(t, h), ynew, f2, None);
        } else if let Some(j) = jac_end {
            j.begin();
            eval_full_at_end(self.sys, &self.rate, t + h, ynew, f2, Some(&mut *j));
            j.finish();
            stats.jacobian_evals += 1;
        } else {
            eval_full_at_end(self.sys, &self.rate, t + h, ynew, f2, None);
        }
        // k3 = W⁻¹[F2 − e32(k2 − F1) − 2(k1 − F0) + hd·T]
        let stage_rates = f2[..n].iter().zip(&k2[..n]).zip(&f1[..n]).zip(&k1[..n]).zip(f0).zip(&tv[..n]);
        for (k, (((((&f2i, &k2i), &f1i), &k1i), &f0i), &d)) in k3[..n].iter_mut().zip(stage_rates) {
            *k = f2i - E32 * (k2i - f1i) - 2.0 * (k1i - f0i) + if time_dep { hd * d } else { 0.0 };
        }
        self.work.solve(self.np, &self.rate, k3);
        stats.rhs_evals += 2;
        for (e, ((&k1i, &k2i), &k3i)) in err[..n].iter_mut().zip(k1[..n].iter().zip(&k2[..n]).zip(&k3[..n])) {
            *e = h / 6.0 * (k1i - 2.0 * k2i + k3i);
        }
        Ok(error_norm(err, y, ynew, &self.atol, self.rtol))
    }
}

/// States inside an accepted step by a shorter step from its start: the work's Jacobian is
/// still the one at the step's start, and the next step evaluates and factors its own.
struct Resampler<'a, 'm> {
    method: &'a mut Method<'m>,
    stages: &'a mut Stages,
    f_end: &'a mut Vec<f64>,
    t0: f64,
    y0: &'a [f64],
    f0: &'a [f64],
    t1: f64,
    y1: &'a [f64],
    f1: &'a [f64],
}

impl Resample for Resampler<'_, '_> {
    fn state_at(&mut self, t: f64, out: &mut [f64]) {
        if t >= self.t1 {
            out.copy_from_slice(self.y1);
            return;
        }
        // The sample's own work is not the integration's: it is left out of the statistics.
        let mut uncounted = Stats::default();
        let h = t - self.t0;
        let at = StepStart { t: self.t0, y: self.y0, f0: self.f0, h, landing: false };
        let stepped = h > 0.0 && self.method.step(self.stages, &at, out, self.f_end, None, &mut uncounted).is_ok();
        if !stepped || !out.iter().all(|v| v.is_finite()) {
            // A factorization that fails on the shorter step (it has not been seen to) falls
            // back to the cubic interpolant rather than failing the run over a sample.
            for (i, o) in out.iter_mut().enumerate() {
                *o = hermite(self.t0, self.t1, self.y0[i], self.f0[i], self.y1[i], self.f1[i], t);
            }
        }
    }
}

/// The step to try next, as the breakpoints and state events cut it.
struct Planned {
    h: f64,
    /// The step the error control asked for, before a landing shortened it.
    h_free: f64,
    landing: bool,
    /// Whether the step ends on a predicted state event.
    on_event: bool,
}

/// One integration run: the state between steps.
struct Run<'a> {
    method: Method<'a>,
    settings: &'a Settings,
    breaks: Vec<f64>,
    next_break: usize,
    stats: Stats,
    t: f64,
    /// The step size proposed for the next step.
    h: f64,
    y: Vec<f64>,
    /// f(t, y).
    f0: Vec<f64>,
    ynew: Vec<f64>,
    f2: Vec<f64>,
    stages: Stages,
    /// Stage vectors of the trace samples' steps, made when the first sample is asked for.
    sample_stages: Option<Stages>,
    sample_f: Vec<f64>,
    /// Whether the work's Jacobian is the one at (t, y).
    have_jac: bool,
    /// The Jacobian at an accepted step's end, from its last stage, swapped into the work
    /// after the observer: the observer's samples still step from the accepted step's start
    /// with its own Jacobian.
    jac_next: Jacobian,
    /// The step proposed after the first accepted step past the last state event, and whether
    /// the step being tried is that first one.
    restart_h: Option<f64>,
    first_after_event: bool,
}

impl<'a> Run<'a> {
    /// The first Jacobian pass at (t0, y0), and the first step proposed.
    fn new(sys: &'a dyn System, t0: f64, y0: &[f64], settings: &'a Settings) -> Self {
        let n = sys.n();
        let mut stats = Stats::default();
        let rate = sys.rate_index().to_vec();
        let mut jac = Jacobian::default();
        let y = y0.to_vec();
        let mut f0 = vec![0.0; n];
        jac.begin();
        eval_full(sys, &rate, t0, &y, &mut f0, Some(&mut jac));
        jac.finish();
        stats.rhs_evals += 1;
        stats.jacobian_evals += 1;
        let jac_next = jac.clone();
        let work = Work::new(sys, jac);
        Self {
            method: Method { sys, np: sys.n_pos(), rate, atol: sys.atol(), rtol: settings.rtol, work },
            settings,
            breaks: sorted_breakpoints(sys, t0),
            next_break: 0,
            stats,
            t: t0,
            h: settings.h_max.min(FIRST_STEP_ROS23_S),
            y,
            f0,
            ynew: vec![0.0; n],
            f2: vec![0.0; n],
            stages: Stages::new(n),
            sample_stages: None,
            sample_f: vec![0.0; n],
            have_jac: true,
            jac_next,
            restart_h: None,
            first_after_event: false,
        }
    }

    /// Whether the run has to end before the next step: done (`Some(Ok)`), or out of steps or
    /// time.
    fn finished(&self) -> Option<Result<Stats, SolveError>> {
        let (settings, t) = (self.settings, self.t);
        if t >= settings.t_end {
            return Some(Ok(self.stats.clone()));
        }
        if self.stats.steps + self.stats.rejected_steps >= settings.max_steps {
            return Some(Err(SolveError::StepLimit { limit: settings.max_steps, t_s: t }));
        }
        if settings.deadline.as_ref().is_some_and(|d| d.passed()) {
            return Some(Err(SolveError::Budget { steps: self.stats.steps, t_s: t }));
        }
        None
    }

    /// The proposed step cut to `h_max`, the end, the next breakpoint (without leaving a
    /// sliver before it) and the next state event.
    fn plan(&mut self) -> Result<Planned, SolveError> {
        let (settings, t, breaks) = (self.settings, self.t, &self.breaks);
        while self.next_break < breaks.len() && breaks[self.next_break] <= t + BREAKPOINT_PASSED_S {
            self.next_break += 1;
        }
        let mut landing = false;
        let mut h = self.h.min(settings.h_max).min(settings.t_end - t);
        let h_free = h;
        if self.next_break < breaks.len() {
            let b = breaks[self.next_break];
            if t + h >= b - LANDING_SHARE_ROS23 * h.max(1e-9) {
                h = b - t;
                landing = true;
            } else if t + 2.0 * h > b {
                // Avoid a sliver step before the breakpoint: split the rest evenly.
                h = 0.5 * (b - t);
            }
        }
        let mut on_event = false;
        if let Some(te) = self.method.sys.next_state_event(t, &self.y, &self.f0, h) {
            if te > t && te < t + h {
                h = te - t;
                landing = true;
                on_event = true;
            }
        }
        if h < UNDERFLOW_ROS23 * t.abs().max(1.0) {
            return Err(SolveError::Failed { t_s: t, reason: Failure::Underflow { h } });
        }
        Ok(Planned { h, h_free, landing, on_event })
    }

    /// The Jacobian at (t, y) where the last step did not leave it; the pass also yields
    /// f(t, y), the same value FSAL carried over.
    fn ensure_jacobian(&mut self) {
        if self.have_jac {
            return;
        }
        let m = &mut self.method;
        m.work.jac.begin();
        eval_full(m.sys, &m.rate, self.t, &self.y, &mut self.f0, Some(&mut m.work.jac));
        m.work.jac.finish();
        self.stats.jacobian_evals += 1;
        self.stats.rhs_evals += 1;
        self.have_jac = true;
    }

    /// Shows the accepted step to the observer, then moves to its end: the state snapped onto
    /// an event, the rate on the breakpoint's right side, the Jacobian from the last stage.
    fn accept(&mut self, plan: &Planned, observer: &mut dyn FnMut(&mut StepView) -> Flow) -> Flow {
        let Planned { h, landing, on_event, .. } = *plan;
        let n = self.y.len();
        self.stats.steps += 1;
        let (t, t_new) = (self.t, self.t + h);
        let flow = {
            let mut resampler = Resampler {
                method: &mut self.method,
                stages: self.sample_stages.get_or_insert_with(|| Stages::new(n)),
                f_end: &mut self.sample_f,
                t0: t,
                y0: &self.y,
                f0: &self.f0,
                t1: t_new,
                y1: &self.ynew,
                f1: &self.f2,
            };
            let mut view = StepView {
                t0: t,
                t1: t_new,
                y0: &self.y,
                f0: &self.f0,
                y1: &self.ynew,
                f1: &self.f2,
                landed: landing,
                resample: &mut resampler,
            };
            observer(&mut view)
        };
        std::mem::swap(&mut self.y, &mut self.ynew);
        self.t = t_new;
        if on_event {
            self.method.sys.snap_to_event(&mut self.y);
        }
        // After a breakpoint, or where the model switched a discrete state, the rates (and
        // Jacobian) of the step's end are not the next step's.
        let fresh = landing || flow == Flow::Changed;
        if fresh {
            // A fresh derivative on the right side of the breakpoint.
            self.method.eval_full(self.t, &self.y, &mut self.f0, None);
            self.stats.rhs_evals += 1;
        } else {
            std::mem::swap(&mut self.f0, &mut self.f2);
        }
        // Otherwise the last stage was the Jacobian pass at the new (t, y).
        self.have_jac = !fresh;
        if !fresh {
            std::mem::swap(&mut self.method.work.jac, &mut self.jac_next);
        }
        flow
    }

    /// The step after an accepted one with error `en`.
    fn propose_after_accept(&mut self, plan: &Planned, en: f64) {
        let fac = StepControl::ROS23.after_accept(en);
        if plan.on_event {
            // The rates jump here and start a transient that the step just landed cannot
            // have seen: its own error says nothing of the next step's, and one landed a
            // sliver short of the surface says less. Restart at what the error control
            // proposed after the last event's first step (none yet: the usual proposal).
            self.h = match self.restart_h {
                Some(r) => (plan.h_free * fac).min(r),
                None => plan.h * fac,
            };
            self.first_after_event = true;
        } else {
            self.h = plan.h * fac;
            if self.first_after_event && !plan.landing {
                self.restart_h = Some(self.h);
            }
            self.first_after_event = false;
        }
    }
}

/// Integrates from (t0, y0) until the observer stops or `settings.t_end` is reached.
pub fn integrate(
    sys: &dyn System,
    t0: f64,
    y0: &[f64],
    settings: &Settings,
    observer: &mut dyn FnMut(&mut StepView) -> Flow,
) -> Result<Stats, SolveError> {
    let mut run = Run::new(sys, t0, y0, settings);
    loop {
        if let Some(end) = run.finished() {
            return end;
        }
        let plan = run.plan()?;
        run.ensure_jacobian();
        // The last stage doubles as the next step's Jacobian pass where that step will start
        // from this one's end unchanged: not at a breakpoint or event, where the next step
        // needs the rates and Jacobian on the other side. (A rejected step wastes the
        // partials; most steps are accepted.)
        let at = StepStart { t: run.t, y: &run.y, f0: &run.f0, h: plan.h, landing: plan.landing };
        let jac_end = (!plan.landing).then_some(&mut run.jac_next);
        let en = run.method.step(&mut run.stages, &at, &mut run.ynew, &mut run.f2, jac_end, &mut run.stats)?;
        let finite = run.ynew.iter().all(|v| v.is_finite());
        if en <= 1.0 && finite {
            if run.accept(&plan, observer) == Flow::Stop {
                return Ok(run.stats);
            }
            run.propose_after_accept(&plan, en);
        } else {
            run.stats.rejected_steps += 1;
            run.h = plan.h * StepControl::ROS23.after_reject(if finite { en } else { f64::INFINITY });
        }
    }
}
