//! Linearly implicit Rosenbrock methods on the Schur-reduced sparse LU, one Jacobian and one
//! LU per step:
//!
//! * [`Scheme::Ros23`] (the default): Shampine & Reichelt's pair (the MATLAB `ode23s`):
//!   order 2 with an order-3 error estimate, L-stable, three solves, the last stage's rate
//!   reused as the next step's first (FSAL).
//! * [`Scheme::Rodas4`]: Hairer & Wanner's RODAS4, order 4 with an embedded order-3
//!   estimate, six stages, L-stable and stiffly accurate (Solving Ordinary Differential
//!   Equations II, 2nd ed., §IV.7, the coefficients of their code `rodas.f`). On the train
//!   models it takes fewer steps but more work in all (BENCHMARKS.md): their steps are set
//!   by transients and switches more than by the smooth stretches a higher order shortens.

use super::sparse_lu::SparseLu;
use super::{
    error_norm, hermite, sorted_breakpoints, Flow, Jacobian, Resample, Settings, SolveError, Stats, StepView, System,
};

const D: f64 = 0.292_893_218_813_452_4; // 1/(2 + √2)
const E32: f64 = 7.414_213_562_373_095; // 6 + √2

/// Which linearly implicit method a run uses.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Scheme {
    /// RODAS4: order 4(3), six stages.
    Rodas4,
    /// ode23s: order 2(3), three stages, FSAL.
    Ros23,
}

impl Scheme {
    /// The name reported in a prediction's solver statistics.
    pub fn name(self) -> &'static str {
        match self {
            Scheme::Rodas4 => "rodas4",
            Scheme::Ros23 => "rosenbrock23",
        }
    }
}

/// RODAS4 in the form (I/(hγ) − J)·k_i = f(t + α_i h, y + Σ a_ij k_j) + Σ (c_ij/h)·k_j + γ_i h·f_t,
/// y₁ = y + Σ m_i k_i, error estimate k₆ (Hairer & Wanner, `rodas.f`, METH = 1).
mod rodas4 {
    pub const S: usize = 6;
    pub const GAMMA: f64 = 0.25;
    pub const ALPHA: [f64; S] = [0.0, 0.386, 0.21, 0.63, 1.0, 1.0];
    /// γ_i = Σ_j γ_ij, the weights of f_t.
    pub const GAMMA_I: [f64; S] = [0.25, -0.1043, 0.1035, -0.362e-1, 0.0, 0.0];
    const A51: f64 = 1.221_224_509_226_641;
    const A52: f64 = 6.019_134_481_288_629;
    const A53: f64 = 12.537_083_329_320_87;
    const A54: f64 = -0.687_886_036_105_895;
    /// Strictly lower triangular a_ij, row by row.
    pub const A: [[f64; S]; S] = [
        [0.0; S],
        [1.544, 0.0, 0.0, 0.0, 0.0, 0.0],
        [0.946_678_528_081_582_6, 0.255_701_169_898_328_4, 0.0, 0.0, 0.0, 0.0],
        [3.314_825_187_068_521, 2.896_124_015_972_201, 0.998_641_913_997_781_7, 0.0, 0.0, 0.0],
        [A51, A52, A53, A54, 0.0, 0.0],
        [A51, A52, A53, A54, 1.0, 0.0],
    ];
    /// Strictly lower triangular c_ij.
    pub const C: [[f64; S]; S] = [
        [0.0; S],
        [-5.6688, 0.0, 0.0, 0.0, 0.0, 0.0],
        [-2.430_093_356_833_875, -0.206_359_915_709_191_5, 0.0, 0.0, 0.0, 0.0],
        [-0.107_352_905_815_137_5, -9.594_562_251_023_355, -20.470_286_148_096_16, 0.0, 0.0, 0.0],
        [7.496_443_313_967_647, -10.246_804_314_643_52, -33.999_903_528_199_05, 11.708_908_932_061_6, 0.0, 0.0],
        [
            8.083_246_795_921_522,
            -7.981_132_988_064_893,
            -31.521_594_328_743_71,
            16.319_305_431_231_36,
            -6.058_818_238_834_054,
            0.0,
        ],
    ];
    /// Solution weights m_i: the last stage's point plus k₆ (stiffly accurate).
    pub const M: [f64; S] = [A51, A52, A53, A54, 1.0, 1.0];
}

/// Marks a triplet whose column is a position: it enters S times (hγ)² through P, the others
/// times hγ.
const POS_BIT: u32 = 1 << 31;

/// Reusable buffers and the symbolic factorization for one system.
///
/// Everything that depends only on the Jacobian's pattern is laid out once here, so that a
/// step's assembly, factorization and solves run over compact precomputed index arrays. Each
/// stored value is still computed by the same operations in the same order as before
/// (the triplets subtracted in recorded order from a cleared matrix with a unit diagonal),
/// so the results are bit-for-bit those of that scheme.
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
    fn factor(&mut self, hd: f64) -> Result<(), String> {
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
    /// RODAS4's stage increments (empty for the three-stage pair).
    ks: Vec<Vec<f64>>,
}

impl Stages {
    fn new(n: usize, scheme: Scheme) -> Self {
        let v = || vec![0.0; n];
        let ks = match scheme {
            Scheme::Rodas4 => (0..rodas4::S).map(|_| v()).collect(),
            Scheme::Ros23 => Vec::new(),
        };
        Self { k1: v(), k2: v(), k3: v(), f1: v(), tv: v(), ytmp: v(), err: v(), ks }
    }
}

/// The system with its split and the factorization: what a step needs besides its vectors.
struct Method<'a> {
    sys: &'a dyn System,
    scheme: Scheme,
    np: usize,
    rate: Vec<usize>,
    atol: Vec<f64>,
    rtol: f64,
    work: Work,
}

/// dy/dt at (t, y), with ∂(du/dt)/∂y into `jac` when given.
fn eval_full(sys: &dyn System, rate: &[usize], t: f64, y: &[f64], out: &mut [f64], jac: Option<&mut Jacobian>) {
    sys.eval(t, y, position_rates(rate, y, out), jac);
}

/// [`eval_full`] through [`System::eval_at_step_end`]: at a step's end, where the observer
/// reads an accepted step.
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

    /// One step of size h from (t, y) with f0 = f(t, y), using the Jacobian in `work`: the
    /// new state into `ynew` and the weighted error norm returned. The three-stage pair also
    /// leaves the rate at the new state in `f2` (the left limit when `landing` on a
    /// breakpoint), and with `jac_end` the Jacobian there from the same pass; RODAS4 leaves
    /// `f2` alone, its caller evaluates the rate where needed.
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
        jac_end: Option<&mut Jacobian>,
        stats: &mut Stats,
    ) -> Result<f64, SolveError> {
        match self.scheme {
            Scheme::Rodas4 => self.step_rodas4(st, t, y, f0, h, landing, ynew, stats),
            Scheme::Ros23 => self.step23(st, t, y, f0, h, landing, ynew, f2, jac_end, stats),
        }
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

    /// One RODAS4 step (see [`rodas4`]), in the scaled form the factorization solves:
    /// (I − hγJ)·k_i = hγ·F_i + γ·Σ c_ij k_j + hγ·γ_i h·T.
    #[allow(clippy::too_many_arguments)]
    fn step_rodas4(
        &mut self,
        st: &mut Stages,
        t: f64,
        y: &[f64],
        f0: &[f64],
        h: f64,
        landing: bool,
        ynew: &mut [f64],
        stats: &mut Stats,
    ) -> Result<f64, SolveError> {
        use rodas4::{A, ALPHA, C, GAMMA, GAMMA_I, M, S};
        let n = y.len();
        let hd = h * GAMMA;
        if let Err(e) = self.work.factor(hd) {
            return Err(SolveError::Failed { t_s: t, reason: e });
        }
        stats.lu_factorizations += 1;
        let time_dep = self.time_derivative(t, y, f0, h, &mut st.tv, stats);
        let Stages { f1, tv, ytmp, ks, .. } = st;
        for i in 0..S {
            let (done, rest) = ks.split_at_mut(i);
            let k = &mut rest[0];
            let fi: &[f64] = if i == 0 {
                f0
            } else {
                ytmp.copy_from_slice(y);
                for (j, kj) in done.iter().enumerate() {
                    let a = A[i][j];
                    if a != 0.0 {
                        ytmp.iter_mut().zip(kj).for_each(|(v, kv)| *v += a * kv);
                    }
                }
                // The last stages sit at t + h: at a breakpoint, on its left side, so that
                // the step sees one smooth segment.
                let ti = if ALPHA[i] == 1.0 && landing { t + h - 1e-9 * h } else { t + ALPHA[i] * h };
                self.eval_full(ti, ytmp, f1, None);
                stats.rhs_evals += 1;
                f1
            };
            let ft = if time_dep { hd * GAMMA_I[i] * h } else { 0.0 };
            for e in 0..n {
                let mut r = hd * fi[e];
                for (j, kj) in done.iter().enumerate() {
                    r += GAMMA * C[i][j] * kj[e];
                }
                k[e] = if time_dep { r + ft * tv[e] } else { r };
            }
            self.work.solve(self.np, &self.rate, k);
        }
        ynew.copy_from_slice(y);
        for (kj, &m) in ks.iter().zip(&M) {
            ynew.iter_mut().zip(kj).for_each(|(v, kv)| *v += m * kv);
        }
        Ok(error_norm(&ks[S - 1], y, ynew, &self.atol, self.rtol))
    }

    /// One step of the three-stage pair, FSAL: the rate at the new state into `f2`, and with
    /// `jac_end` the Jacobian there (the factorization is done by then, so the evaluation of
    /// the last stage can also be the next step's Jacobian pass).
    #[allow(clippy::too_many_arguments)]
    fn step23(
        &mut self,
        st: &mut Stages,
        t: f64,
        y: &[f64],
        f0: &[f64],
        h: f64,
        landing: bool,
        ynew: &mut [f64],
        f2: &mut [f64],
        jac_end: Option<&mut Jacobian>,
        stats: &mut Stats,
    ) -> Result<f64, SolveError> {
        let n = y.len();
        let hd = h * D;
        if let Err(e) = self.work.factor(hd) {
            return Err(SolveError::Failed { t_s: t, reason: e });
        }
        stats.lu_factorizations += 1;
        let Stages { k1, k2, k3, f1, tv, ytmp, err, .. } = st;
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
        // Off a landing this is the point the observer reads if the step is accepted.
        if landing {
            self.eval_full(t + h - 1e-9 * h, ynew, f2, None);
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
        let stepped = h > 0.0
            && self
                .method
                .step(self.stages, self.t0, self.y0, self.f0, h, false, out, self.f_end, None, &mut uncounted)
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

/// Integrates from (t0, y0) with the order-2(3) pair (the default) until the observer stops
/// or `settings.t_end` is reached.
pub fn integrate(
    sys: &dyn System,
    t0: f64,
    y0: &[f64],
    settings: &Settings,
    observer: &mut dyn FnMut(&mut StepView) -> Flow,
) -> Result<Stats, SolveError> {
    integrate_with(Scheme::Ros23, sys, t0, y0, settings, observer)
}

/// The same with RODAS4.
pub fn integrate_rodas4(
    sys: &dyn System,
    t0: f64,
    y0: &[f64],
    settings: &Settings,
    observer: &mut dyn FnMut(&mut StepView) -> Flow,
) -> Result<Stats, SolveError> {
    integrate_with(Scheme::Rodas4, sys, t0, y0, settings, observer)
}

/// Integrates from (t0, y0) with the given method until the observer stops or
/// `settings.t_end` is reached.
pub fn integrate_with(
    scheme: Scheme,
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
    // RODAS4 evaluates the next step's Jacobian at an accepted step's end before the observer
    // (the pass yields the rate there, which the observer needs), into this second buffer: the
    // observer's samples still step from the accepted step's start with its own Jacobian.
    let mut jac_next = jac.clone();
    let work = Work::new(sys, jac);
    let mut method = Method { sys, scheme, np, rate, atol: sys.atol(), rtol: settings.rtol, work };
    let mut have_jac = true;
    let (exponent, grow_max) = match scheme {
        Scheme::Rodas4 => (-0.25, 6.0),
        Scheme::Ros23 => (-1.0 / 3.0, 5.0),
    };
    let safety = match scheme {
        Scheme::Rodas4 => 0.9,
        Scheme::Ros23 => 0.8,
    };

    let mut stages = Stages::new(n, scheme);
    // Stage vectors of the trace samples' steps, made when the first sample is asked for.
    let mut sample_stages: Option<Stages> = None;
    let mut sample_f = vec![0.0; n];
    let mut ynew = vec![0.0; n];
    let mut f2 = vec![0.0; n];

    let mut t = t0;
    let mut h = (settings.h_max).min(1e-3);
    // RODAS4 follows Hairer & Wanner's control: no growth right after a rejection, and a
    // rejection shrinks by the estimate alone (the pair halves at least, as it always did).
    let (no_growth_after_reject, shrink_max) = match scheme {
        Scheme::Rodas4 => (true, 0.9),
        Scheme::Ros23 => (false, 0.5),
    };
    let mut last_rejected = false;
    // The step proposed after the first accepted step past the last state event, and whether
    // the step being tried is that first one.
    let mut restart_h: Option<f64> = None;
    let mut first_after_event = false;
    loop {
        if t >= settings.t_end {
            return Ok(stats);
        }
        if stats.steps + stats.rejected_steps >= settings.max_steps {
            return Err(SolveError::StepLimit { limit: settings.max_steps, t_s: t });
        }
        if settings.deadline.as_ref().is_some_and(|d| d.passed()) {
            return Err(SolveError::Budget { steps: stats.steps, t_s: t });
        }
        while next_break < breaks.len() && breaks[next_break] <= t + 1e-12 {
            next_break += 1;
        }
        let mut landing = false;
        h = h.min(settings.h_max).min(settings.t_end - t);
        // The step the error control asked for, before a landing shortens it.
        let h_free = h;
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
        // The pair's last stage doubles as the next step's Jacobian pass where that step will
        // start from this one's end unchanged: not at a breakpoint or event, where the next
        // step needs the rates and Jacobian on the other side. (A rejected step wastes the
        // partials; most steps are accepted.)
        let end_jac = scheme == Scheme::Ros23 && !landing;
        let en = method.step(
            &mut stages,
            t,
            &y,
            &f0,
            h,
            landing,
            &mut ynew,
            &mut f2,
            end_jac.then_some(&mut jac_next),
            &mut stats,
        )?;
        let finite = ynew.iter().all(|v| v.is_finite());
        if en <= 1.0 && finite {
            stats.steps += 1;
            let t_new = t + h;
            let mut next_jac_ready = end_jac;
            if scheme == Scheme::Rodas4 {
                if landing {
                    method.eval_full(t_new - 1e-9 * h, &ynew, &mut f2, None);
                    stats.rhs_evals += 1;
                } else {
                    jac_next.begin();
                    eval_full_at_end(sys, &method.rate, t_new, &ynew, &mut f2, Some(&mut jac_next));
                    jac_next.finish();
                    stats.jacobian_evals += 1;
                    stats.rhs_evals += 1;
                    next_jac_ready = true;
                }
            }
            let flow = {
                let mut resampler = Resampler {
                    method: &mut method,
                    stages: sample_stages.get_or_insert_with(|| Stages::new(n, scheme)),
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
                // A fresh derivative on the right side of the breakpoint (RODAS4's next
                // Jacobian pass yields it).
                if scheme == Scheme::Ros23 {
                    method.eval_full(t, &y, &mut f0, None);
                    stats.rhs_evals += 1;
                }
            } else {
                std::mem::swap(&mut f0, &mut f2);
            }
            have_jac = next_jac_ready;
            if next_jac_ready {
                std::mem::swap(&mut method.work.jac, &mut jac_next);
            }
            if flow == Flow::Stop {
                return Ok(stats);
            }
            let mut fac = if en == 0.0 { grow_max } else { (safety * en.powf(exponent)).clamp(0.2, grow_max) };
            if no_growth_after_reject && last_rejected {
                fac = fac.min(1.0);
            }
            last_rejected = false;
            if on_event {
                // The rates jump here and start a transient that the step just landed cannot
                // have seen: its own error says nothing of the next step's, and one landed a
                // sliver short of the surface says less. Restart at what the error control
                // proposed after the last event's first step (none yet: the usual proposal).
                h = match restart_h {
                    Some(r) => (h_free * fac).min(r),
                    None => h * fac,
                };
                first_after_event = true;
            } else {
                h *= fac;
                if first_after_event && !landing {
                    restart_h = Some(h);
                }
                first_after_event = false;
            }
        } else {
            stats.rejected_steps += 1;
            let fac = if finite && en.is_finite() { (safety * en.powf(exponent)).clamp(0.1, shrink_max) } else { 0.1 };
            last_rejected = true;
            h *= fac;
        }
    }
}
