//! The model as the solver ([`System`]) and the predictor ([`TrainModel`]) see it.

use super::super::forces::Sink;
use super::super::{Observation, TrainModel, WorkTerms};
use super::{estimator, tb, xb, xw, zb, FullModel, Law, AUDIT, TC, WHEEL_VELOCITY_ATOL, XC, ZC};
use crate::engine::adhesion::{Adhesion, Interpolation};
use crate::engine::scenario::Control;
use crate::engine::solver::{Jacobian, System};

impl System for FullModel {
    fn n_pos(&self) -> usize {
        self.n_pos
    }
    fn n(&self) -> usize {
        self.n
    }
    fn rate_index(&self) -> &[usize] {
        &self.rate
    }
    fn eval(&self, t: f64, y: &[f64], dudt: &mut [f64], mut jac: Option<&mut Jacobian>) {
        if self.observed.take(t, y, dudt, jac.as_deref_mut()) {
            return;
        }
        dudt.iter_mut().for_each(|v| *v = 0.0);
        let mut sink = Sink { dudt, jac };
        self.evaluate(t, y, &mut sink, None);
    }
    fn eval_at_step_end(&self, t: f64, y: &[f64], dudt: &mut [f64], jac: Option<&mut Jacobian>) {
        self.step_end.keep(t, y, |o| {
            self.prepare_observation(o);
            dudt.iter_mut().for_each(|v| *v = 0.0);
            self.evaluate(t, y, &mut Sink { dudt, jac }, Some(o));
        });
    }
    fn elimination_order(&self) -> Vec<usize> {
        let mut order = Vec::with_capacity(self.n - self.n_pos);
        for (i, c) in self.cars.iter().enumerate().filter(|(_, c)| c.lumped.is_none()) {
            for q in 0..c.nws {
                order.push(c.u_off + xw(q));
                order.push(c.u_off + c.om(q));
            }
            let nu = self.law.as_ref().map(|l| l.sizes().1).unwrap_or(0);
            for k in self.ctrls.iter().filter(|k| k.car == i) {
                order.extend(k.u_off..k.u_off + nu);
            }
            for b in 0..2 {
                order.extend([c.u_off + xb(b), c.u_off + zb(b), c.u_off + tb(b)]);
            }
        }
        for c in &self.cars {
            if c.lumped.is_some() {
                order.push(c.u_off + XC);
            } else {
                order.extend([c.u_off + XC, c.u_off + ZC, c.u_off + TC]);
            }
        }
        if let Some(a) = self.audit_off {
            order.extend(a..a + AUDIT);
        }
        order
    }
    fn atol(&self) -> Vec<f64> {
        let s = self.scenario.model.rtol / 1e-6;
        let mut a = vec![0.0; self.n];
        let np = self.n_pos;
        for c in &self.cars {
            for j in 0..c.np() {
                // Absolute tolerances at rtol 1e-6, scaled with rtol. The carbody's x and ẋ
                // carry the stopping distance; bogies and wheelsets ride on suspensions whose
                // fast, well-damped motion matters to the distance only through its mean, and
                // vertical and pitch states only through the axle loads (1e-6 m on a primary
                // spring is 120 N of a 320 kN axle load).
                let bogies = |coord: fn(usize) -> usize| (0..2).any(|b| j == coord(b));
                let (pa, va) = if j == XC {
                    (1e-4, 1e-5)
                } else if bogies(xb) {
                    (1e-4, 1e-4)
                } else if j == ZC || bogies(zb) || j == TC || bogies(tb) {
                    (1e-6, 1e-5)
                } else {
                    (1e-4, WHEEL_VELOCITY_ATOL)
                };
                a[c.p_off + j] = pa * s;
                a[np + c.u_off + j] = va * s;
            }
            if c.lumped.is_some() {
                continue;
            }
            for q in 0..c.nws {
                a[np + c.u_off + c.om(q)] = WHEEL_VELOCITY_ATOL / c.p.wheel_radius_m * s;
            }
        }
        for k in &self.ctrls {
            match &self.law {
                Some(Law::Mrac(_)) => {
                    use crate::engine::control::mrac::var::{rate, PHI1, PHI2, POSITIONS};
                    // y_m, q₁, q₂ and their rates.
                    for j in 0..POSITIONS {
                        a[k.p_off + j] = 1e-5 * s;
                    }
                    for j in 0..POSITIONS {
                        a[np + k.u_off + j] = 1e-4 * s;
                    }
                    // φ₁, φ₂ matter only through u = φ₁r − φ₂y_p: 1e-3 is 0.1 % of the command.
                    for j in [rate(PHI1), rate(PHI2)] {
                        a[np + k.u_off + j] = 1e-3 * s;
                    }
                    if self.estimates_slope() {
                        // Filtered creep torque (N·m), creepage (about 1e-3), load (N), the mean
                        // square creepage rate and σ (about 50; 1e-3 of σ is 1e-5 of y_p at the
                        // target).
                        use estimator::var::*;
                        let e = np + k.u_off + crate::engine::control::mrac::var::RATES;
                        let states = [
                            (C1, 1.0),
                            (C2, 1.0),
                            (X1, 1e-8),
                            (X2, 1e-8),
                            (N1, 1.0),
                            (N2, 1.0),
                            (R, 1e-6),
                            (SIGMA, 1e-2),
                        ];
                        for (j, tol) in states {
                            a[e + j] = tol * s;
                        }
                    }
                }
                Some(Law::Pid(_)) => {
                    // ∫e (s) and the filtered y_p (-).
                    a[np + k.u_off] = 1e-5 * s;
                    a[np + k.u_off + 1] = 1e-4 * s;
                }
                None => {}
            }
        }
        if let Some(o) = self.audit_off {
            for i in 0..AUDIT {
                a[np + o + i] = 1.0 * s;
            }
        }
        a
    }
    fn time_breakpoints(&self) -> Vec<f64> {
        self.env.breakpoints.clone()
    }
    fn next_state_event(&self, t: f64, y: &[f64], dydt: &[f64], h: f64) -> Option<f64> {
        self.next_mu_step(t, y, dydt, h)
    }

    fn snap_to_event(&self, y: &mut [f64]) {
        self.snap_to_mu_step(y)
    }

    fn depends_on_time(&self, t0: f64, t1: f64) -> bool {
        let app = self.scenario.braking.application;
        let ramp = (t1 > app.delay_s && t0 < app.delay_s + app.ramp_s)
            || matches!(self.scenario.braking.control, Control::TorqueRamp { .. });
        let table =
            matches!(self.env.adhesion.model(), Adhesion::ByTime(tb) if tb.interpolation == Interpolation::Linear);
        ramp || table || self.env.air_depends_on_time(t0, t1)
    }
}

impl FullModel {
    /// Sizes `o` for this consist and clears what [`FullModel::evaluate`] sums into it.
    fn prepare_observation(&self, o: &mut Observation) {
        if o.normalized_creep.len() != self.cars.len() {
            *o = Observation::for_consist(&self.axle_counts());
        }
        o.shoe_force_n = 0.0;
        if self.env.pneumatic.is_some() && o.cylinder_kpa.len() != self.cars.len() {
            o.cylinder_kpa = vec![0.0; self.cars.len()];
        }
    }
}

impl TrainModel for FullModel {
    fn accept_step(&self, o: &Observation) -> bool {
        let changed =
            self.cars.iter().filter_map(|c| c.lumped.as_ref()).fold(false, |changed, l| l.accept(o) | changed);
        if changed {
            self.observed.forget();
        }
        changed
    }
    fn initial_state(&self) -> Vec<f64> {
        self.observed.forget();
        self.cars.iter().filter_map(|c| c.lumped.as_ref()).for_each(|l| l.reset());
        let v0 = self.scenario.initial_speed_mps;
        let mut y = vec![0.0; self.n];
        let np = self.n_pos;
        for c in &self.cars {
            let base = np + c.u_off;
            y[base + XC] = v0;
            if c.lumped.is_some() {
                continue;
            }
            for b in 0..2 {
                y[base + xb(b)] = v0;
            }
            for q in 0..c.nws {
                y[base + xw(q)] = v0;
                y[base + c.om(q)] = v0 / c.p.wheel_radius_m;
            }
        }
        if let Some(Law::Mrac(m)) = &self.law {
            for k in &self.ctrls {
                use crate::engine::control::mrac::var::{rate, PHI1, PHI2, RATES};
                y[np + k.u_off + rate(PHI1)] = m.initial_phi1;
                y[np + k.u_off + rate(PHI2)] = m.initial_phi2;
                if let (Some(curve), true) = (&self.curve, self.estimates_slope()) {
                    // No torque, no creep, the wheel rolling at the train's speed, and the
                    // slope of the linear creep region: the table's first row.
                    use estimator::var::*;
                    let r0 = self.cars[k.car].p.wheel_radius_m;
                    let e = np + k.u_off + RATES;
                    y[e + N1] = self.cars[k.car].n0_n;
                    y[e + N2] = y[e + N1];
                    y[e + SIGMA] = 1.0 / (r0 * curve.first_ratio_per_m());
                }
            }
        }
        y
    }

    fn observe_into(&self, t: f64, y: &[f64], dydt: &[f64], o: &mut Observation) {
        // An accepted step's end was observed by the pass that evaluated it; anywhere else
        // (trace samples, the two sides of a landing) the model is evaluated here.
        let seen = self.step_end.take(t, y, o);
        if !seen {
            self.prepare_observation(o);
            // At the state of the observation just read but another time: a landing's right
            // side, where the solver next asks for the rates and the Jacobian. The pass makes
            // the Jacobian too (a trace sample, elsewhere, does not pay for one).
            let with_jacobian = self.step_end.read_at(y);
            self.observed.fill(t, y, self.n - self.n_pos, with_jacobian, |dudt, jac| {
                self.evaluate(t, y, &mut Sink { dudt, jac }, Some(o));
            });
        }
        o.front_position_m = y[self.front_position_index()];
        o.mean_speed_mps = self.momentum.iter().map(|&(i, w)| w * y[i]).sum();
        o.mean_accel_mps2 = self.momentum.iter().map(|&(i, w)| w * dydt[i]).sum();
        let (ke, pe) = self.energies(y, o);
        o.kinetic_energy_j = ke;
        o.elastic_energy_j = pe;
        if let Some(a) = self.audit_off {
            let b = self.n_pos + a;
            // The spin of lumped axles that locked: the one energy a lumped car moves at once.
            let spin_j: f64 = self.cars.iter().filter_map(|c| c.lumped.as_ref()).map(|l| l.spin_work_j(o)).sum();
            o.work_j = Some(WorkTerms {
                brakes_j: y[b] + spin_j,
                resistance_j: y[b + 1],
                creep_j: y[b + 2],
                dampers_j: y[b + 3],
            });
        }
    }

    fn momentum_weights(&self) -> &[(usize, f64)] {
        &self.momentum
    }

    fn front_position_index(&self) -> usize {
        self.cars[0].p_off + XC
    }

    fn holding_n(&self, t: f64, y: &[f64]) -> (f64, f64) {
        let centres: Vec<f64> = self.cars.iter().map(|c| c.x0_m + y[c.p_off + XC]).collect();
        self.env.holding_n(&self.scenario.vehicles, t, &centres)
    }

    fn axle_counts(&self) -> Vec<usize> {
        self.cars.iter().map(|c| c.nws).collect()
    }

    fn measurement(&self) -> Option<crate::engine::control::MeasurementKind> {
        // Only the MRAC carries the online estimator's states; the PID reads without it.
        match &self.scenario.braking.control {
            Control::Mrac(m) => Some(m.measurement.kind()),
            Control::Pid(p) => Some(p.measurement.without_estimator()),
            Control::Notch { .. } | Control::TorqueRamp { .. } => None,
        }
    }
}
