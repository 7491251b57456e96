//! Linearly implicit Rosenbrock method of Shampine & Reichelt (the MATLAB `ode23s` pair):
//! order 2 with an order-3 error estimate, L-stable, one LU per step, three solves, and the
//! last stage's rate reused as the next step's first (FSAL).

use super::sparse_lu::SparseLu;
use super::{
    error_norm, hermite, sorted_breakpoints, Flow, Jacobian, Resample, Settings, SolveError, Stats, StepView, System,
};
use std::time::Instant;

const D: f64 = 0.292_893_218_813_452_4; // 1/(2 + √2)
const E32: f64 = 7.414_213_562_373_095; // 6 + √2

/// Reusable buffers and the symbolic factorization for one system.
struct Work {
    lu: SparseLu,
    /// For each Jacobian triplet, where it lands in S and whether it multiplies hγ (u column)
    /// or (hγ)² (position column, through P).
    target: Vec<(usize, bool)>,
    diag: Vec<usize>,
    /// Triplet indices with a position column (the Gp block), for Gp·rp.
    pos_entries: Vec<usize>,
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
        let target = jac
            .rows
            .iter()
            .zip(&jac.cols)
            .map(|(&r, &c)| {
                let c = c as usize;
                let idx = lu.index_of(r as usize, map(c)).unwrap_or(usize::MAX);
                (idx, c < np)
            })
            .collect();
        let diag = (0..nu).map(|i| lu.index_of(i, i).unwrap_or(usize::MAX)).collect();
        let pos_entries = (0..jac.cols.len()).filter(|&k| (jac.cols[k] as usize) < np).collect();
        Self { lu, target, diag, pos_entries, jac }
    }

    /// Assembles and factors S = I − hd·Gu − (hd)²·Gp·P.
    fn factor(&mut self, hd: f64) -> Result<(), String> {
        let vals = self.lu.values_mut();
        vals.iter_mut().for_each(|v| *v = 0.0);
        for &d in &self.diag {
            vals[d] = 1.0;
        }
        for (k, &(idx, is_pos)) in self.target.iter().enumerate() {
            let scale = if is_pos { hd * hd } else { hd };
            vals[idx] -= scale * self.jac.vals[k];
        }
        self.lu.factor()
    }

    /// Solves (I − hd·J) x = r in place for the full state, r = [rp; ru].
    fn solve(&mut self, np: usize, rate: &[usize], hd: f64, r: &mut [f64], scratch: &mut [f64]) {
        let (rp, ru) = r.split_at_mut(np);
        // ru += hd · Gp · rp
        scratch.copy_from_slice(ru);
        for &k in &self.pos_entries {
            scratch[self.jac.rows[k] as usize] += hd * self.jac.vals[k] * rp[self.jac.cols[k] as usize];
        }
        self.lu.solve(scratch);
        ru.copy_from_slice(scratch);
        for (j, &ri) in rate.iter().enumerate() {
            rp[j] += hd * ru[ri];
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
    scratch: Vec<f64>,
    err: Vec<f64>,
}

impl Stages {
    fn new(n: usize, np: usize) -> Self {
        let v = || vec![0.0; n];
        Self { k1: v(), k2: v(), k3: v(), f1: v(), tv: v(), ytmp: v(), scratch: vec![0.0; n - np], err: v() }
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

/// dy/dt at (t, y), with ∂(du/dt)/∂y into `jac` when given.
fn eval_full(sys: &dyn System, rate: &[usize], t: f64, y: &[f64], out: &mut [f64], jac: Option<&mut Jacobian>) {
    let np = rate.len();
    let (dp, du) = out.split_at_mut(np);
    for (j, &r) in rate.iter().enumerate() {
        dp[j] = y[np + r];
    }
    sys.eval(t, y, du, jac);
}

impl Method<'_> {
    fn eval_full(&self, t: f64, y: &[f64], out: &mut [f64], jac: Option<&mut Jacobian>) {
        eval_full(self.sys, &self.rate, t, y, out, jac);
    }

    /// One step of size h from (t, y) with f0 = f(t, y), using the Jacobian in `work`: the
    /// new state into `ynew`, the rate there into `f2` (the left limit when `landing` on a
    /// breakpoint), and the weighted error norm returned.
    #[allow(clippy::too_many_arguments)]
    fn step(
        &mut self,
        st: &mut Stages,
        t: f64,
        y: &[f64],
        f0: &[f64],
        h: f64,
        landing: bool,
        ynew: &mut [f64],
        f2: &mut [f64],
        stats: &mut Stats,
    ) -> Result<f64, SolveError> {
        let n = y.len();
        let hd = h * D;
        if let Err(e) = self.work.factor(hd) {
            return Err(SolveError::Failed { t_s: t, reason: e });
        }
        stats.lu_factorizations += 1;
        let Stages { k1, k2, k3, f1, tv, ytmp, scratch, err } = st;
        // T = ∂f/∂t by a forward difference, only where the model depends on time.
        let time_dep = self.sys.depends_on_time(t, t + h);
        if time_dep {
            let dt = 1e-7 * h.max(1e-6);
            self.eval_full(t + dt, y, tv, None);
            stats.rhs_evals += 1;
            for i in 0..n {
                tv[i] = (tv[i] - f0[i]) / dt;
            }
        }
        // k1 = W⁻¹(F0 + hd·T)
        for i in 0..n {
            k1[i] = f0[i] + if time_dep { hd * tv[i] } else { 0.0 };
        }
        self.work.solve(self.np, &self.rate, hd, k1, scratch);
        // F1 = f(t + h/2, y + h/2·k1); k2 = W⁻¹(F1 − k1) + k1
        for i in 0..n {
            ytmp[i] = y[i] + 0.5 * h * k1[i];
        }
        self.eval_full(t + 0.5 * h, ytmp, f1, None);
        for i in 0..n {
            k2[i] = f1[i] - k1[i];
        }
        self.work.solve(self.np, &self.rate, hd, k2, scratch);
        for i in 0..n {
            k2[i] += k1[i];
            ynew[i] = y[i] + h * k2[i];
        }
        // F2 at the end; at a breakpoint take the left limit so the estimate sees one segment.
        let t_end_eval = if landing { t + h - 1e-9 * h } else { t + h };
        self.eval_full(t_end_eval, ynew, f2, None);
        // k3 = W⁻¹[F2 − e32(k2 − F1) − 2(k1 − F0) + hd·T]
        for i in 0..n {
            k3[i] = f2[i] - E32 * (k2[i] - f1[i]) - 2.0 * (k1[i] - f0[i]) + if time_dep { hd * tv[i] } else { 0.0 };
        }
        self.work.solve(self.np, &self.rate, hd, k3, scratch);
        stats.rhs_evals += 2;
        for i in 0..n {
            err[i] = h / 6.0 * (k1[i] - 2.0 * k2[i] + k3[i]);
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
        let stepped = h > 0.0
            && self
                .method
                .step(self.stages, self.t0, self.y0, self.f0, h, false, out, self.f_end, &mut uncounted)
                .is_ok();
        if !stepped || !out.iter().all(|v| v.is_finite()) {
            // A factorization that fails on the shorter step (it has not been seen to) falls
            // back to the cubic interpolant rather than failing the run over a sample.
            for (i, o) in out.iter_mut().enumerate() {
                *o = hermite(self.t0, self.t1, self.y0[i], self.f0[i], self.y1[i], self.f1[i], t);
            }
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
    let n = sys.n();
    let np = sys.n_pos();
    let breaks = sorted_breakpoints(sys, t0);
    let mut next_break = 0usize;
    let mut stats = Stats::default();

    let rate = sys.rate_index().to_vec();
    let mut jac = Jacobian::default();
    let mut y = y0.to_vec();
    let mut f0 = vec![0.0; n];
    jac.begin();
    eval_full(sys, &rate, t0, &y, &mut f0, Some(&mut jac));
    jac.finish();
    stats.rhs_evals += 1;
    stats.jacobian_evals += 1;
    let work = Work::new(sys, jac);
    let mut method = Method { sys, np, rate, atol: sys.atol(), rtol: settings.rtol, work };
    let mut have_jac = true;

    let mut stages = Stages::new(n, np);
    // Stage vectors of the trace samples' steps, made when the first sample is asked for.
    let mut sample_stages: Option<Stages> = None;
    let mut sample_f = vec![0.0; n];
    let mut ynew = vec![0.0; n];
    let mut f2 = vec![0.0; n];

    let mut t = t0;
    let mut h = (settings.h_max).min(1e-3);
    loop {
        if t >= settings.t_end {
            return Ok(stats);
        }
        if stats.steps + stats.rejected_steps >= settings.max_steps {
            return Err(SolveError::StepLimit { limit: settings.max_steps, t_s: t });
        }
        if let Some(d) = settings.deadline {
            if Instant::now() >= d {
                return Err(SolveError::Budget { steps: stats.steps, t_s: t });
            }
        }
        while next_break < breaks.len() && breaks[next_break] <= t + 1e-12 {
            next_break += 1;
        }
        let mut landing = false;
        h = h.min(settings.h_max).min(settings.t_end - t);
        if next_break < breaks.len() {
            let b = breaks[next_break];
            if t + h >= b - 1e-9 * h.max(1e-9) {
                h = b - t;
                landing = true;
            } else if t + 2.0 * h > b {
                // Avoid a sliver step before the breakpoint: split the rest evenly.
                h = 0.5 * (b - t);
            }
        }
        let mut on_event = false;
        if let Some(te) = sys.next_state_event(t, &y, &f0, h) {
            if te > t && te < t + h {
                h = te - t;
                landing = true;
                on_event = true;
            }
        }
        if h < 1e-12 * t.abs().max(1.0) {
            return Err(SolveError::Failed { t_s: t, reason: format!("step size {h:e} underflow") });
        }
        if !have_jac {
            // The Jacobian pass also yields f(t, y), the same value FSAL carried over.
            method.work.jac.begin();
            eval_full(sys, &method.rate, t, &y, &mut f0, Some(&mut method.work.jac));
            method.work.jac.finish();
            stats.jacobian_evals += 1;
            stats.rhs_evals += 1;
            have_jac = true;
        }
        let en = method.step(&mut stages, t, &y, &f0, h, landing, &mut ynew, &mut f2, &mut stats)?;
        let finite = ynew.iter().all(|v| v.is_finite());
        if en <= 1.0 && finite {
            stats.steps += 1;
            let t_new = t + h;
            let flow = {
                let mut resampler = Resampler {
                    method: &mut method,
                    stages: sample_stages.get_or_insert_with(|| Stages::new(n, np)),
                    f_end: &mut sample_f,
                    t0: t,
                    y0: &y,
                    f0: &f0,
                    t1: t_new,
                    y1: &ynew,
                    f1: &f2,
                };
                let mut view = StepView {
                    t0: t,
                    t1: t_new,
                    y0: &y,
                    f0: &f0,
                    y1: &ynew,
                    f1: &f2,
                    landed: landing,
                    resample: &mut resampler,
                };
                observer(&mut view)
            };
            std::mem::swap(&mut y, &mut ynew);
            t = t_new;
            if on_event {
                sys.snap_to_event(&mut y);
            }
            if landing {
                // A fresh derivative on the right side of the breakpoint.
                method.eval_full(t, &y, &mut f0, None);
                stats.rhs_evals += 1;
            } else {
                std::mem::swap(&mut f0, &mut f2);
            }
            have_jac = false;
            if flow == Flow::Stop {
                return Ok(stats);
            }
            let fac = if en == 0.0 { 5.0 } else { (0.8 * en.powf(-1.0 / 3.0)).clamp(0.2, 5.0) };
            h *= fac;
        } else {
            stats.rejected_steps += 1;
            let fac = if finite && en.is_finite() { (0.8 * en.powf(-1.0 / 3.0)).clamp(0.1, 0.5) } else { 0.1 };
            h *= fac;
        }
    }
}
