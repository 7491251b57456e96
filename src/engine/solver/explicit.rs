//! Adaptive explicit Dormand–Prince 5(4) with steps capped at the dissertation's 1 ms: an
//! integrator that shares nothing with the implicit one but the equations, kept to
//! cross-check it and as the benchmark baseline.

use super::step_control::{
    left_of_end, StepControl, BREAKPOINT_PASSED_S, FIRST_STEP_DOPRI5_S, LANDING_DOPRI5_S, UNDERFLOW_DOPRI5,
};
use super::{error_norm, sorted_breakpoints, Failure, Flow, Resample, Settings, SolveError, Stats, StepView, System};

const C: [f64; 7] = [0.0, 0.2, 0.3, 0.8, 8.0 / 9.0, 1.0, 1.0];
const A: [[f64; 6]; 7] = [
    [0.0; 6],
    [0.2, 0.0, 0.0, 0.0, 0.0, 0.0],
    [3.0 / 40.0, 9.0 / 40.0, 0.0, 0.0, 0.0, 0.0],
    [44.0 / 45.0, -56.0 / 15.0, 32.0 / 9.0, 0.0, 0.0, 0.0],
    [19372.0 / 6561.0, -25360.0 / 2187.0, 64448.0 / 6561.0, -212.0 / 729.0, 0.0, 0.0],
    [9017.0 / 3168.0, -355.0 / 33.0, 46732.0 / 5247.0, 49.0 / 176.0, -5103.0 / 18656.0, 0.0],
    [35.0 / 384.0, 0.0, 500.0 / 1113.0, 125.0 / 192.0, -2187.0 / 6784.0, 11.0 / 84.0],
];
/// 5th-order minus 4th-order weights.
const E: [f64; 7] =
    [71.0 / 57600.0, 0.0, -71.0 / 16695.0, 71.0 / 1920.0, -17253.0 / 339200.0, 22.0 / 525.0, -1.0 / 40.0];

/// Where a step starts and how long it is.
#[derive(Clone, Copy)]
struct StepStart<'a> {
    t: f64,
    y: &'a [f64],
    h: f64,
    /// Whether t + h is a breakpoint: the last stages are evaluated on its left side.
    landing: bool,
}

/// The six stages after `k[0] = f(t, y)`: the new state into `ynew`, its rate into `k[6]`
/// (the left limit when landing on a breakpoint).
fn stages(sys: &dyn System, k: &mut [Vec<f64>], at: StepStart, ytmp: &mut [f64], ynew: &mut [f64]) {
    let StepStart { t, y, h, landing } = at;
    for s in 1..7 {
        for i in 0..y.len() {
            let mut acc = y[i];
            for (j, kj) in k.iter().enumerate().take(s) {
                acc += h * A[s][j] * kj[i];
            }
            ytmp[i] = acc;
        }
        let ts = if landing && s >= 5 { left_of_end(t, h) } else { t + C[s] * h };
        let (_, tail) = k.split_at_mut(s);
        sys.rhs(ts, ytmp, &mut tail[0]);
        if s == 6 {
            ynew.copy_from_slice(ytmp);
        }
    }
}

/// States inside an accepted step by a shorter step from its start, in stage vectors of its
/// own: the step's `k[0]` and `k[6]` carry over to the next one.
struct Resampler<'a> {
    sys: &'a dyn System,
    k: &'a mut Vec<Vec<f64>>,
    ytmp: &'a mut [f64],
    t0: f64,
    y0: &'a [f64],
    f0: &'a [f64],
    t1: f64,
    y1: &'a [f64],
}

impl Resample for Resampler<'_> {
    fn state_at(&mut self, t: f64, out: &mut [f64]) {
        if t >= self.t1 || t <= self.t0 {
            out.copy_from_slice(if t <= self.t0 { self.y0 } else { self.y1 });
            return;
        }
        if self.k.is_empty() {
            *self.k = (0..7).map(|_| vec![0.0; self.y0.len()]).collect();
        }
        self.k[0].copy_from_slice(self.f0);
        let at = StepStart { t: self.t0, y: self.y0, h: t - self.t0, landing: false };
        stages(self.sys, self.k, at, self.ytmp, out);
    }
}

/// Integrates with DOPRI5, `h ≤ settings.h_max`.
pub fn integrate(
    sys: &dyn System,
    t0: f64,
    y0: &[f64],
    settings: &Settings,
    observer: &mut dyn FnMut(&mut StepView) -> Flow,
) -> Result<Stats, SolveError> {
    let n = sys.n();
    let atol = sys.atol();
    let breaks = sorted_breakpoints(sys, t0);
    let mut next_break = 0usize;
    let mut stats = Stats::default();
    let mut k: Vec<Vec<f64>> = (0..7).map(|_| vec![0.0; n]).collect();
    // Stage vectors of the trace samples' steps, made when the first sample is asked for.
    let mut sample_k: Vec<Vec<f64>> = Vec::new();
    let mut y = y0.to_vec();
    let mut ytmp = vec![0.0; n];
    let mut ynew = vec![0.0; n];
    let mut err = vec![0.0; n];
    let mut t = t0;
    sys.rhs(t, &y, &mut k[0]);
    stats.rhs_evals += 1;
    let mut h = settings.h_max.min(FIRST_STEP_DOPRI5_S);
    loop {
        if t >= settings.t_end {
            return Ok(stats);
        }
        if stats.steps + stats.rejected_steps >= settings.max_steps {
            return Err(SolveError::StepLimit { limit: settings.max_steps, t_s: t });
        }
        // The clock every 64 steps (a step of a short train costs little more than reading
        // it), the cancellation every step (a step of a long train costs milliseconds).
        if let Some(d) = &settings.deadline {
            if d.is_cancelled() || (stats.steps % 64 == 0 && d.passed()) {
                return Err(SolveError::Budget { steps: stats.steps, t_s: t });
            }
        }
        while next_break < breaks.len() && breaks[next_break] <= t + BREAKPOINT_PASSED_S {
            next_break += 1;
        }
        h = h.min(settings.h_max).min(settings.t_end - t);
        let mut landing = false;
        if next_break < breaks.len() && t + h >= breaks[next_break] - LANDING_DOPRI5_S {
            h = breaks[next_break] - t;
            landing = true;
        }
        if h < UNDERFLOW_DOPRI5 * t.abs().max(1.0) {
            return Err(SolveError::Failed { t_s: t, reason: Failure::Underflow { h } });
        }
        stages(sys, &mut k, StepStart { t, y: &y, h, landing }, &mut ytmp, &mut ynew);
        stats.rhs_evals += 6;
        for i in 0..n {
            let mut e = 0.0;
            for (j, kj) in k.iter().enumerate() {
                e += E[j] * kj[i];
            }
            err[i] = h * e;
        }
        let en = error_norm(&err, &y, &ynew, &atol, settings.rtol);
        if en <= 1.0 && ynew.iter().all(|v| v.is_finite()) {
            stats.steps += 1;
            let t_new = t + h;
            let flow = {
                let mut resampler = Resampler {
                    sys,
                    k: &mut sample_k,
                    ytmp: &mut ytmp,
                    t0: t,
                    y0: &y,
                    f0: &k[0],
                    t1: t_new,
                    y1: &ynew,
                };
                let mut view = StepView {
                    t0: t,
                    t1: t_new,
                    y0: &y,
                    f0: &k[0],
                    y1: &ynew,
                    f1: &k[6],
                    landed: landing,
                    resample: &mut resampler,
                };
                observer(&mut view)
            };
            std::mem::swap(&mut y, &mut ynew);
            t = t_new;
            if landing || flow == Flow::Changed {
                sys.rhs(t, &y, &mut k[0]);
                stats.rhs_evals += 1;
            } else {
                k.swap(0, 6);
            }
            if flow == Flow::Stop {
                return Ok(stats);
            }
            h *= StepControl::DOPRI5.after_accept(en);
        } else {
            stats.rejected_steps += 1;
            h *= StepControl::DOPRI5.after_reject(en);
        }
    }
}
