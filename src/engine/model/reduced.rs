//! Reduced fidelity: one longitudinal degree of freedom per vehicle, for long consists.
//!
//! Each vehicle is a [`Lumped`] point mass carrying its wheelsets' spin inertia, with
//! quasi-static wheel spin and its axles' dynamic loads (quasi-static pitch); the locomotives'
//! dynamic brakes and their controllers' reference models are [`super::tracking`]'s. Couplers,
//! resistances, brakes and μ follow the same laws as the full model.

use super::environment::Environment;
use super::forces::{Pass, Sink};
use super::lumped::{Cols, Lumped, Meeting, Pull};
use super::tracking::{Braked, RefCols, TrackingBrakes};
use super::{Observation, StepEndObservation, TrainModel, WorkTerms};
use crate::engine::adhesion::Adhesion;
use crate::engine::control::{MracParams, PidParams};
use crate::engine::coupler::CouplerForce;
use crate::engine::disturbance::{self, Target};
use crate::engine::scenario::Control;
use crate::engine::scenario::Scenario;
use crate::engine::solver::{Jacobian, System};
use crate::engine::vehicle::VehicleParams;

/// The reduced model of a scenario: y = [x_1..x_n, y_m of each locomotive | v_1..v_n,
/// ẏ_m of each locomotive].
pub struct ReducedModel {
    /// The locomotives' dynamic brakes and reference models.
    tracking: TrackingBrakes,
    n_ctrl: usize,
    cars: Vec<VehicleParams>,
    /// Every vehicle's lumped constants.
    lumped: Vec<Lumped>,
    rate: Vec<usize>,
    /// Adhesion, track, couplers, resistance, contact: what the full model reads too.
    env: Environment,
    scenario: Scenario,
    momentum: Vec<(usize, f64)>,
    /// What the last evaluation at a step's end observed, for the observer's reading.
    step_end: StepEndObservation,
}

impl ReducedModel {
    /// Builds the model.
    pub fn new(s: &Scenario) -> Self {
        let n = s.vehicles.len();
        let env = Environment::new(s);
        let tracking = TrackingBrakes::new(s, &env.ellipse);
        let n_ctrl = tracking.n_ctrl();
        let np = n + n_ctrl;
        let total: f64 = s.vehicles.iter().map(|v| v.total_mass_kg()).sum();
        Self {
            tracking,
            n_ctrl,
            cars: s.vehicles.clone(),
            lumped: s
                .vehicles
                .iter()
                .zip(s.vehicle_centres_m())
                .enumerate()
                .map(|(i, (v, x0))| Lumped::of(s, i, v, x0))
                .collect(),
            rate: (0..np).collect(),
            env,
            scenario: s.clone(),
            momentum: s.vehicles.iter().enumerate().map(|(i, v)| (np + i, v.total_mass_kg() / total)).collect(),
            step_end: StepEndObservation::default(),
        }
    }

    /// Sizes `o` for this consist and clears what [`ReducedModel::evaluate`] sums into it.
    fn prepare_observation(&self, o: &mut Observation) {
        let n = self.cars.len();
        if o.normalized_creep.len() != n {
            *o = Observation::for_consist(&self.axle_counts());
        }
        o.controllers.clear();
        o.shoe_force_n = 0.0;
        if self.env.pneumatic.is_some() && o.cylinder_kpa.len() != n {
            o.cylinder_kpa = vec![0.0; n];
        }
    }

    fn evaluate(&self, t: f64, y: &[f64], sink: &mut Sink, obs: Option<&mut Observation>) {
        let n = self.cars.len();
        let np = n + self.n_ctrl;
        // A lumped vehicle's energy terms; the reduced model keeps no audit.
        let mut pass = Pass { t, sink, power: WorkTerms::default(), obs };
        let mut front_coupler: Option<CouplerForce> = None;
        for i in 0..n {
            let p = &self.cars[i];
            let lv = &self.lumped[i];
            let (x, v) = (y[i], y[np + i]);
            let w = lv.wheel(&self.scenario, &self.env, t, x, v);
            let rc = self.tracking.controller_of(i).map(|k| RefCols { ym: n + k, ymd: np + n + k, row: n + k });
            let braked = Braked { i, p, n0_n: lv.n0_n, v_col: np + i, rc, w: &w };
            let dynb = self.tracking.brake(&self.scenario, braked, t, y, pass.sink);
            let cols = Cols { x: i, v: np + i, row: i };
            let rear = self.coupler_behind(i, t, y);
            let pull = Pull::new(
                cols,
                front_coupler.map(|cp| (cp, Cols { x: i - 1, v: np + i - 1, row: i - 1 })),
                rear.map(|cp| (cp, Cols { x: i + 1, v: np + i + 1, row: i + 1 })),
            );
            let ld = lv.loads(&self.env, v, &w, &dynb, &pull);
            lv.apply(&self.env, cols, y, Meeting { wheel: &w, dynb: &dynb, pull: &pull, loads: &ld }, &mut pass);
            self.apply_couplers(i, ld.mass_kg, front_coupler.take(), rear.as_ref(), &mut pass);
            front_coupler = rear;
            if let Some(o) = pass.obs() {
                self.tracking.observe(&self.scenario, braked, t, y, &dynb, o);
            }
        }
    }

    /// The coupler between vehicle i and the one behind it (none behind the last), with the
    /// chapter-6 factor.
    fn coupler_behind(&self, i: usize, t: f64, y: &[f64]) -> Option<CouplerForce> {
        let np = self.cars.len() + self.n_ctrl;
        (i + 1 < self.cars.len()).then(|| {
            let mut cp = self.env.coupler.force(y[i] - y[i + 1], y[np + i] - y[np + i + 1]);
            let fc = disturbance::factor(&self.scenario.model.disturbances, Target::CouplerStiffnessAndDamping, t);
            cp.force_n *= fc;
            cp.d_disp *= fc;
            cp.d_rate *= fc;
            cp
        })
    }

    /// Vehicle i's couplers on its own row at its mass `m` (which depends on whether its wheels
    /// slide): each row takes both in its own turn, the front one's force found in the turn
    /// before.
    fn apply_couplers(
        &self,
        i: usize,
        m: f64,
        front: Option<CouplerForce>,
        rear: Option<&CouplerForce>,
        pass: &mut Pass,
    ) {
        let np = self.cars.len() + self.n_ctrl;
        if let Some(cp) = front {
            pass.sink.apply(
                &[(i, 1.0 / m)],
                cp.force_n,
                &[(i - 1, cp.d_disp), (i, -cp.d_disp), (np + i - 1, cp.d_rate), (np + i, -cp.d_rate)],
            );
        }
        if let Some(cp) = rear {
            pass.sink.apply(
                &[(i, -1.0 / m)],
                cp.force_n,
                &[(i, cp.d_disp), (i + 1, -cp.d_disp), (np + i, cp.d_rate), (np + i + 1, -cp.d_rate)],
            );
            if let Some(o) = pass.obs() {
                o.coupler_force_n[i] = cp.force_n;
            }
        }
    }
}

impl System for ReducedModel {
    fn n_pos(&self) -> usize {
        self.cars.len() + self.n_ctrl
    }
    fn n(&self) -> usize {
        2 * (self.cars.len() + self.n_ctrl)
    }
    fn rate_index(&self) -> &[usize] {
        &self.rate
    }
    fn eval(&self, t: f64, y: &[f64], dudt: &mut [f64], jac: Option<&mut Jacobian>) {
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
        // Reference models first (each couples to its own locomotive only), then the chain.
        let n = self.cars.len();
        (n..n + self.n_ctrl).chain(0..n).collect()
    }
    fn atol(&self) -> Vec<f64> {
        let s = self.scenario.model.rtol / 1e-6;
        let (n, c) = (self.cars.len(), self.n_ctrl);
        let np = n + c;
        (0..2 * np)
            .map(|i| match i {
                _ if i < n => 1e-4,
                _ if i < np => 1e-5,
                _ if i < np + n => 1e-5,
                _ => 1e-4,
            } * s)
            .collect()
    }
    fn time_breakpoints(&self) -> Vec<f64> {
        self.env.breakpoints.clone()
    }
    fn depends_on_time(&self, t0: f64, t1: f64) -> bool {
        let app = self.scenario.braking.application;
        t1 > app.delay_s && t0 < app.delay_s + app.ramp_s
            || matches!(self.env.adhesion.model(), Adhesion::ByTime(_))
            || matches!(self.scenario.braking.control, Control::TorqueRamp { .. })
            || self.env.air_depends_on_time(t0, t1)
    }
}

impl TrainModel for ReducedModel {
    fn accept_step(&self, o: &Observation) -> bool {
        self.lumped.iter().fold(false, |changed, l| l.accept(o) | changed)
    }
    fn initial_state(&self) -> Vec<f64> {
        self.lumped.iter().for_each(Lumped::reset);
        let n = self.cars.len();
        let np = n + self.n_ctrl;
        let mut y = vec![0.0; 2 * np];
        y[np..np + n].iter_mut().for_each(|v| *v = self.scenario.initial_speed_mps);
        y
    }
    fn observe_into(&self, t: f64, y: &[f64], dydt: &[f64], o: &mut Observation) {
        let n = self.cars.len();
        let np = n + self.n_ctrl;
        // An accepted step's end was observed by the pass that evaluated it; anywhere else
        // (trace samples, the two sides of a landing) the model is evaluated here.
        if !self.step_end.take(t, y, o) {
            self.prepare_observation(o);
            let mut scratch = vec![0.0; np];
            let mut sink = Sink { dudt: &mut scratch, jac: None };
            self.evaluate(t, y, &mut sink, Some(o));
        }
        o.front_position_m = y[0];
        o.mean_speed_mps = self.momentum.iter().map(|&(i, w)| w * y[i]).sum();
        o.mean_accel_mps2 = self.momentum.iter().map(|&(i, w)| w * dydt[i]).sum();
        // The evaluation above left each axle's normalized creep: 1 where its wheels slide.
        o.kinetic_energy_j = (0..n).map(|i| self.lumped[i].kinetic_energy_j(y[np + i], Lumped::rolling_in(o, i))).sum();
    }
    fn momentum_weights(&self) -> &[(usize, f64)] {
        &self.momentum
    }
    fn front_position_index(&self) -> usize {
        0
    }
    fn holding_n(&self, t: f64, y: &[f64]) -> (f64, f64) {
        let centres: Vec<f64> = self.lumped.iter().zip(y).map(|(l, x)| l.x0_m + x).collect();
        self.env.holding_n(&self.cars, t, &centres)
    }
    fn axle_counts(&self) -> Vec<usize> {
        self.cars.iter().map(|c| c.axles()).collect()
    }

    fn measurement(&self) -> Option<crate::engine::control::MeasurementKind> {
        // No estimator states here: `estimated` reads the curve at the static axle loads.
        match &self.scenario.braking.control {
            Control::Mrac(MracParams { measurement, .. }) | Control::Pid(PidParams { measurement, .. }) => {
                Some(measurement.without_estimator())
            }
            Control::Notch { .. } | Control::TorqueRamp { .. } => None,
        }
    }
}
