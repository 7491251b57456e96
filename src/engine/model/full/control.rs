//! The closed-loop controllers of the locomotives' axles (ch. 5.3, physics.md §6): each
//! controller's rates into the sink and its command, with ∂u/∂y, for the axles it drives.

use super::super::forces::Sink;
use super::{AxleContact, Ctrl, CtrlOut, FullModel, Law};
use crate::engine::control::estimator::{self, Measurement, SlopeEstimator};
use crate::engine::control::mrac::{var, MracParams, DEPENDS_ON};
use crate::engine::control::PidParams;
use crate::engine::disturbance::Target;
use crate::engine::model::ControllerObservation;

impl FullModel {
    /// Evaluates every controller: rates into the sink, commands returned for the axles.
    pub(super) fn controllers(&self, t: f64, y: &[f64], sink: &mut Sink) -> Vec<CtrlOut> {
        match &self.law {
            None => Vec::new(),
            Some(Law::Mrac(m)) => self.mrac_controllers(m, t, y, sink),
            Some(Law::Pid(p)) => self.pid_controllers(p, t, y, sink),
        }
    }

    /// What every controller law reads: its axle's contact, the application envelope, and the
    /// desired output u_c with its slope at the axle's speed.
    fn controller_inputs(
        &self,
        k: &Ctrl,
        t: f64,
        y: &[f64],
        desired: &crate::engine::control::DesiredOutput,
        partials: bool,
    ) -> (AxleContact, f64, f64, f64) {
        let ac = self.axle_contact(t, y, &self.cars[k.car], k.q, partials);
        let (uc, duc) = desired.at(ac.v);
        (ac, self.scenario.braking.application.factor(t), uc, duc)
    }

    fn pid_controllers(&self, p: &PidParams, t: f64, y: &[f64], sink: &mut Sink) -> Vec<CtrlOut> {
        use crate::engine::control::pid::var;
        let np = self.n_pos;
        self.ctrls
            .iter()
            .map(|k| {
                let (ac, app, uc, duc) = self.controller_inputs(k, t, y, &p.desired, sink.jac.is_some());
                let mut z = [0.0; var::N];
                z[var::I] = y[np + k.u_off];
                z[var::Q] = y[np + k.u_off + 1];
                z[var::R] = app * uc;
                let r0 = self.cars[k.car].p.wheel_radius_m;
                let (yp, yp_cols, ratio) = self.measured_output(&p.measurement, &ac, t, r0);
                z[var::YP] = yp;
                let r = p.rates_with(&z, sink.jac.is_some());
                // The measured output's columns are the contact's (ideal or calibrated).
                let expand = |d: &[f64; var::N]| -> [(usize, f64); 10] {
                    let mut out = [(0usize, 0.0); 10];
                    out[0] = (np + k.u_off, d[var::I]);
                    out[1] = (np + k.u_off + 1, d[var::Q]);
                    out[2] = (ac.cols[0], d[var::R] * app * duc + d[var::YP] * yp_cols[0].1);
                    for i in 1..7 {
                        out[2 + i] = (yp_cols[i].0, d[var::YP] * yp_cols[i].1);
                    }
                    out[9] = (ac.cols[0], 0.0);
                    out
                };
                for i in 0..2 {
                    sink.apply(&[(k.u_off + i, 1.0)], r.rates[i], &expand(&r.partials[i]));
                }
                CtrlOut {
                    u_sat: r.u_sat,
                    d_usat: expand(&r.d_usat),
                    obs: ControllerObservation {
                        plant_output: ac.cf.normalized,
                        measured_output: yp,
                        n_over_s_t_per_m: ratio,
                        reference_output: z[var::R],
                        reference_input: z[var::R],
                        command: r.u_sat,
                        saturated: r.u <= 0.0 || r.u >= 1.0,
                        phi1: 0.0,
                        phi2: 0.0,
                    },
                    ac,
                }
            })
            .collect()
    }

    fn mrac_controllers(&self, m: &MracParams, t: f64, y: &[f64], sink: &mut Sink) -> Vec<CtrlOut> {
        let np = self.n_pos;
        self.ctrls
            .iter()
            .map(|k| {
                let (ac, app, uc, duc) = self.controller_inputs(k, t, y, &m.desired, sink.jac.is_some());
                let r0 = self.cars[k.car].p.wheel_radius_m;
                let est_off = np + k.u_off + var::RATES;
                // y_p as the controller reads it, with its partials as (column, value).
                let (yp, yp_cols, ratio) = match (&m.measurement, &self.curve) {
                    (Measurement::Estimated(_), Some(curve)) => {
                        let (x, dx) = SlopeEstimator::ratio(y[est_off + estimator::var::SIGMA], r0);
                        let (yv, dy) = curve.at(x);
                        let mut cols = [(est_off + estimator::var::SIGMA, 0.0); 7];
                        cols[0].1 = dy * dx;
                        (yv, cols, Some(x))
                    }
                    _ => self.measured_output(&m.measurement, &ac, t, r0),
                };
                let mut z = [0.0; var::N];
                for j in 0..var::POSITIONS {
                    z[j] = y[k.p_off + j];
                }
                for j in 0..var::RATES {
                    z[var::POSITIONS + j] = y[np + k.u_off + j];
                }
                z[var::R] = app * uc;
                z[var::YP] = yp;
                let jacobian = sink.jac.is_some();
                let r = m.rates_with(&z, jacobian);
                // Column of each controller variable; R expands through the speed, y_p through
                // the contact (ideal) or the slope estimate.
                let col = |v: usize| if v < var::POSITIONS { k.p_off + v } else { np + k.u_off + var::rate(v) };
                // By variable: the states', then R's one column, then y_p's seven.
                let expand = |d: &[f64; var::N]| -> [(usize, f64); var::YP + 7] {
                    let mut out = [(0usize, 0.0); var::YP + 7];
                    for v in 0..var::R {
                        out[v] = (col(v), d[v]);
                    }
                    out[var::R] = (ac.cols[0], d[var::R] * app * duc);
                    for i in 0..7 {
                        out[var::YP + i] = (yp_cols[i].0, d[var::YP] * yp_cols[i].1);
                    }
                    out
                };
                for (i, reads) in DEPENDS_ON.iter().enumerate() {
                    let row = [(k.u_off + i, 1.0)];
                    if !jacobian {
                        sink.apply(&row, r.rates[i], &[]);
                        continue;
                    }
                    // Only the variables the rate reads: the rest are zero in every pass.
                    let d = &r.partials[i];
                    let mut partials = [(0usize, 0.0); 16];
                    let mut n = 0;
                    for &v in *reads {
                        match v {
                            var::R => {
                                partials[n] = (ac.cols[0], d[var::R] * app * duc);
                                n += 1;
                            }
                            var::YP => {
                                for &(c, dy) in &yp_cols {
                                    partials[n] = (c, d[var::YP] * dy);
                                    n += 1;
                                }
                            }
                            _ => {
                                partials[n] = (col(v), d[v]);
                                n += 1;
                            }
                        }
                    }
                    sink.apply(&row, r.rates[i], &partials[..n]);
                }
                let du = expand(&r.d_usat);
                let mut d_usat = [(0usize, 0.0); 10];
                // u depends on φ₁, φ₂, r and y_p only.
                d_usat[0] = du[var::PHI1];
                d_usat[1] = du[var::PHI2];
                d_usat[2..10].copy_from_slice(&du[var::R..]);
                if let Measurement::Estimated(est) = &m.measurement {
                    self.slope_estimator(est, k, &ac, r0, y, sink);
                }
                CtrlOut {
                    u_sat: r.u_sat,
                    d_usat,
                    obs: ControllerObservation {
                        plant_output: ac.cf.normalized,
                        measured_output: yp,
                        n_over_s_t_per_m: ratio,
                        reference_output: z[var::YM],
                        reference_input: z[var::R],
                        command: r.u_sat,
                        saturated: r.u <= 0.0 || r.u >= 1.0,
                        phi1: z[var::PHI1],
                        phi2: z[var::PHI2],
                    },
                    ac,
                }
            })
            .collect()
    }

    /// y_p as a controller without estimator states reads it, with its partials as (column of
    /// y, value) over the contact's columns, and N/S_T when read through the curve.
    ///
    /// Calibrated: S_T is the axle's torque/creep slope at its operating point,
    /// `σ = d(c/(N·r₀))/dξ = 2·g/N` for the two wheels' slope g at the contact's load and μ
    /// (the creepage disturbance scales the slope the sensors see), and N the undisturbed
    /// axle load the locomotive measures.
    fn measured_output(
        &self,
        meas: &Measurement,
        ac: &AxleContact,
        t: f64,
        r0: f64,
    ) -> (f64, [(usize, f64); 7], Option<f64>) {
        // A law without estimator states (the PID) reads `Estimated` as `Calibrated`.
        let curve = match (meas, &self.curve) {
            (Measurement::Calibrated | Measurement::Estimated(_), Some(curve)) => curve,
            _ => return (ac.cf.normalized, std::array::from_fn(|i| (ac.cols[i], ac.d_norm[i])), None),
        };
        let (fx, fn_) = (self.dist(Target::LongitudinalCreepage, t), self.dist(Target::NormalLoad, t));
        let (_, dxi_v, dxi_w) = ac.creepage;
        // The contact's own slope: creep_force ran at this creepage, load and μ.
        let g = ac.cf.slope;
        let n = ac.n_axle;
        let sigma = 2.0 * fx * g.slope_n / n;
        let (x, dx) = SlopeEstimator::ratio(sigma, r0);
        let (yv, dy) = curve.at(x);
        // ∂σ/∂column: creepage (V, ω), μ (V, position) and load (the suspension columns).
        let a = 2.0 * fx / n;
        let mut ds = [0.0; 7];
        ds[0] = a * (g.d_creepage * fx * dxi_v + g.d_mu * ac.mu.d_speed);
        ds[1] = a * (g.d_creepage * fx * dxi_w + g.d_mu * ac.d_mu_d_omega);
        ds[2] = a * g.d_mu * ac.mu.d_position;
        for j in 0..4 {
            ds[3 + j] = a * g.d_load * 0.5 * fn_ * ac.d_load[j] - sigma / n * ac.d_load[j];
        }
        (yv, std::array::from_fn(|i| (ac.cols[i], dy * dx * ds[i])), Some(x))
    }

    /// Rates of a controller's S_T estimator (see [`estimator`]) from what the locomotive
    /// measures on its axle: the creep torque c = τ + I·ω̇ (a disturbance observer on the
    /// spin equation from the torque the drive applies and the measured wheel speed; taken as
    /// exact here, its bandwidth being far above the estimator's filter), the creepage from
    /// wheel and ground speed, and the normal load (undisturbed: the sensor's reading).
    fn slope_estimator(&self, est: &SlopeEstimator, k: &Ctrl, ac: &AxleContact, r0: f64, y: &[f64], sink: &mut Sink) {
        use estimator::var::*;
        let off = self.n_pos + k.u_off + var::RATES;
        let (xi, dxi_v, dxi_w) = ac.creepage;
        let mut z = [0.0; N];
        z[..STATES].copy_from_slice(&y[off..off + STATES]);
        z[CREEP] = -2.0 * r0 * ac.cf.force_n;
        z[XI] = xi;
        z[LOAD] = ac.n_axle;
        let (rates, d) = if sink.jac.is_some() { est.rates(&z, r0) } else { (est.values(&z, r0), [[0.0; N]; STATES]) };
        for i in 0..STATES {
            let di = &d[i];
            let mut partials = [(0usize, 0.0); STATES + 7 + 2 + 4];
            for j in 0..STATES {
                partials[j] = (off + j, di[j]);
            }
            for j in 0..7 {
                partials[STATES + j] = (ac.cols[j], -2.0 * r0 * ac.d_force[j] * di[CREEP]);
            }
            let b = STATES + 7;
            partials[b] = (ac.cols[0], dxi_v * di[XI]);
            partials[b + 1] = (ac.cols[1], dxi_w * di[XI]);
            for j in 0..4 {
                partials[b + 2 + j] = (ac.cols[3 + j], ac.d_load[j] * di[LOAD]);
            }
            sink.apply(&[(k.u_off + var::RATES + i, 1.0)], rates[i], &partials);
        }
    }
}
