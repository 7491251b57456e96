//! Reduced fidelity: one longitudinal degree of freedom per vehicle, for long consists.
//!
//! Each vehicle is a point mass carrying its wheelsets' spin inertia (I/r² per axle) and its
//! static axle loads. Wheel spin is quasi-static: the creep force on an axle balances its brake
//! torque, `2|F_cr|·r0 = τ`, up to the adhesion limit μN where the wheel slides. Couplers,
//! resistances, brakes and μ follow the same laws as the full model.

use super::forces::Sink;
use super::{Observation, TrainModel};
use crate::engine::adhesion::Adhesion;
use crate::engine::brakes::MotorKind;
use crate::engine::contact::{normalized_creep, Ellipse};
use crate::engine::coupler::CouplerParams;
use crate::engine::resistance::RollingResistance;
use crate::engine::scenario::{Scenario, GRAVITY_MPS2};
use crate::engine::solver::{Jacobian, System};
use crate::engine::track::Track;
use crate::engine::vehicle::{VehicleKind, VehicleParams};

/// The reduced model of a scenario: y = [x_1..x_n, v_1..v_n].
pub struct ReducedModel {
    cars: Vec<VehicleParams>,
    x0: Vec<f64>,
    m_eff: Vec<f64>,
    n0: Vec<f64>,
    w_ws_t: Vec<f64>,
    drag: Vec<f64>,
    rate: Vec<usize>,
    adhesion: Adhesion,
    track: Track,
    level: bool,
    coupler: CouplerParams,
    rolling: RollingResistance,
    ellipse: Ellipse,
    scenario: Scenario,
    eps: f64,
    momentum: Vec<(usize, f64)>,
    breakpoints: Vec<f64>,
}

impl ReducedModel {
    /// Builds the model.
    pub fn new(s: &Scenario) -> Self {
        let n = s.vehicles.len();
        let total: f64 = s.vehicles.iter().map(|v| v.total_mass_kg()).sum();
        let mut breakpoints = s.braking.application.breakpoints().to_vec();
        breakpoints.extend(s.adhesion.time_breakpoints());
        Self {
            cars: s.vehicles.clone(),
            x0: s.vehicle_centres_m(),
            m_eff: s.vehicles.iter().map(|v| v.effective_mass_kg()).collect(),
            n0: s.vehicles.iter().map(|v| v.static_axle_load_n(GRAVITY_MPS2)).collect(),
            w_ws_t: s.vehicles.iter().map(|v| v.total_mass_kg() / 1000.0 / v.axles() as f64).collect(),
            drag: s
                .vehicles
                .iter()
                .map(|v| {
                    if s.model.aero_drag {
                        s.model.resistance.drag_coefficient_ns2_per_m2(v.drag_coefficient, v.frontal_area_m2)
                    } else {
                        0.0
                    }
                })
                .collect(),
            rate: (0..n).collect(),
            adhesion: s.adhesion.clone(),
            track: s.track.clone(),
            level: s.track.gradient_permille.iter().all(|r| r.1 == 0.0) && s.track.curves.is_empty(),
            coupler: s.model.coupler,
            rolling: s.model.resistance.rolling(),
            ellipse: s.model.contact.ellipse(),
            scenario: s.clone(),
            eps: s.model.low_speed_mps / 10.0,
            momentum: s.vehicles.iter().enumerate().map(|(i, v)| (n + i, v.total_mass_kg() / total)).collect(),
            breakpoints,
        }
    }

    /// Brake torque demanded on one axle at speed v (N·m) and its derivative in v.
    fn torque(&self, t: f64, kind: VehicleKind, v: f64, r0: f64) -> (f64, f64) {
        let b = &self.scenario.braking;
        let mut tq = 0.0;
        let mut dtq = 0.0;
        if kind == VehicleKind::Locomotive {
            let cmd = b.application.factor(t) * b.control.notch_fraction().unwrap_or(0.0);
            if cmd > 0.0 {
                let (a, d) = match b.motor {
                    MotorKind::Dc => b.dc.available_torque(v),
                    MotorKind::Ac => {
                        let (a, dw) = b.ac.available_torque(v / r0, r0);
                        (a, dw / r0)
                    }
                };
                tq += cmd * a;
                dtq += cmd * d;
            }
        }
        if let Some(ab) = &b.air_brake {
            let (a, d) = ab.schedule(v);
            let th = (v / self.eps).tanh();
            tq += a * th;
            dtq += d * th + a * (1.0 - th * th) / self.eps;
        }
        (tq, dtq)
    }

    fn evaluate(&self, t: f64, y: &[f64], sink: &mut Sink, mut obs: Option<&mut Observation>) {
        let n = self.cars.len();
        for i in 0..n {
            let p = &self.cars[i];
            let (x, v) = (y[i], y[n + i]);
            let m = self.m_eff[i];
            let r0 = p.wheel_radius_m;
            let nax = p.axles();
            let (tq, dtq) = self.torque(t, p.kind, v, r0);
            let ad = self.adhesion.at(t, self.x0[i] + x, v);
            let cap = ad.mu * self.n0[i];
            let demand = tq / r0;
            // Quasi-static spin: the axle's creep force carries the brake up to μN.
            let (f_axle, df_v, df_x) = if demand.abs() < cap {
                (demand, dtq / r0, 0.0)
            } else {
                (
                    cap * demand.signum(),
                    self.n0[i] * ad.d_speed * demand.signum(),
                    self.n0[i] * ad.d_position * demand.signum(),
                )
            };
            let (frr, dfrr) = self.rolling.force(self.w_ws_t[i], v, self.eps);
            let fd = self.drag[i] * v * v.abs();
            let dfd = 2.0 * self.drag[i] * v.abs();
            let k = nax as f64;
            sink.apply(&[(i, -1.0 / m)], k * (f_axle + frr) + fd, &[(n + i, k * (df_v + dfrr) + dfd), (i, k * df_x)]);
            if !self.level {
                let (f, df) = self.track.force_at(self.x0[i] + x, p.total_mass_kg(), GRAVITY_MPS2);
                sink.apply(&[(i, -1.0 / m)], f, &[(i, df)]);
            }
            if i + 1 < n {
                let cp = self.coupler.force(x - y[i + 1], v - y[n + i + 1]);
                sink.apply(
                    &[(i, -1.0 / m), (i + 1, 1.0 / self.m_eff[i + 1])],
                    cp.force_n,
                    &[(i, cp.d_disp), (i + 1, -cp.d_disp), (n + i, cp.d_rate), (n + i + 1, -cp.d_rate)],
                );
                if let Some(o) = obs.as_deref_mut() {
                    o.coupler_force_n[i] = cp.force_n;
                }
            }
            if let Some(o) = obs.as_deref_mut() {
                let fnorm = if cap > 0.0 { (demand.abs() / cap).min(1.0) } else { 0.0 };
                let xi = if fnorm >= 1.0 { 1.0 } else { self.creepage_for(fnorm, 0.5 * self.n0[i], ad.mu) };
                let dyn_t = if p.kind == VehicleKind::Locomotive {
                    self.torque(t, p.kind, v, r0).0 - self.air_only(v)
                } else {
                    0.0
                };
                for q in 0..nax {
                    o.normalized_creep[i][q] = fnorm;
                    o.creepage[i][q] = xi;
                    o.axle_load_n[i][q] = self.n0[i];
                    o.axle_speed_mps[i][q] = v;
                    o.mu[i][q] = ad.mu;
                    o.dynamic_torque_nm[i][q] = dyn_t;
                    o.air_torque_nm[i][q] = self.air_only(v);
                }
                if i == 0 {
                    let b = &self.scenario.braking;
                    match b.motor {
                        MotorKind::Dc => o.motor_current_a = Some(dyn_t / b.dc.axle_torque_per_amp()),
                        MotorKind::Ac => o.excitation_frequency_hz = Some(b.ac.excitation_frequency_hz(dyn_t, v / r0)),
                    }
                }
            }
        }
    }

    fn air_only(&self, v: f64) -> f64 {
        self.scenario.braking.air_brake.map(|ab| ab.schedule(v).0 * (v / self.eps).tanh()).unwrap_or(0.0)
    }

    /// Creepage that gives a normalized creep force `fnorm` (inverse of Kalker's f by bisection).
    fn creepage_for(&self, fnorm: f64, wheel_load: f64, mu: f64) -> f64 {
        let (mut lo, mut hi) = (0.0, 1.0);
        for _ in 0..50 {
            let m = 0.5 * (lo + hi);
            if normalized_creep(m).0 < fnorm {
                lo = m;
            } else {
                hi = m;
            }
        }
        let tau = 0.5 * (lo + hi);
        let (a, b) = self.ellipse.semi_axes_m(wheel_load);
        let phi = crate::engine::contact::kalker::kalker_phi(a, b, self.ellipse.poisson_ratio);
        let k = std::f64::consts::PI * a * b * self.ellipse.shear_modulus_pa / (3.0 * phi);
        tau * mu * wheel_load / k
    }
}

impl System for ReducedModel {
    fn n_pos(&self) -> usize {
        self.cars.len()
    }
    fn n(&self) -> usize {
        2 * self.cars.len()
    }
    fn rate_index(&self) -> &[usize] {
        &self.rate
    }
    fn eval(&self, t: f64, y: &[f64], dudt: &mut [f64], jac: Option<&mut Jacobian>) {
        dudt.iter_mut().for_each(|v| *v = 0.0);
        let mut sink = Sink { dudt, jac };
        self.evaluate(t, y, &mut sink, None);
    }
    fn elimination_order(&self) -> Vec<usize> {
        (0..self.cars.len()).collect()
    }
    fn atol(&self) -> Vec<f64> {
        let s = self.scenario.model.rtol / 1e-6;
        let n = self.cars.len();
        (0..2 * n).map(|i| if i < n { 1e-4 * s } else { 1e-5 * s }).collect()
    }
    fn time_breakpoints(&self) -> Vec<f64> {
        self.breakpoints.clone()
    }
    fn depends_on_time(&self, t0: f64, t1: f64) -> bool {
        let app = self.scenario.braking.application;
        t1 > app.delay_s && t0 < app.delay_s + app.ramp_s || matches!(&self.adhesion, Adhesion::ByTime(_))
    }
}

impl TrainModel for ReducedModel {
    fn initial_state(&self) -> Vec<f64> {
        let n = self.cars.len();
        let mut y = vec![0.0; 2 * n];
        y[n..].iter_mut().for_each(|v| *v = self.scenario.initial_speed_mps);
        y
    }
    fn observe(&self, t: f64, y: &[f64], dydt: &[f64]) -> Observation {
        let n = self.cars.len();
        let axles: Vec<Vec<f64>> = self.cars.iter().map(|c| vec![0.0; c.axles()]).collect();
        let mut o = Observation {
            normalized_creep: axles.clone(),
            creepage: axles.clone(),
            axle_load_n: axles.clone(),
            axle_speed_mps: axles.clone(),
            mu: axles.clone(),
            dynamic_torque_nm: axles.clone(),
            air_torque_nm: axles,
            coupler_force_n: vec![0.0; n.saturating_sub(1)],
            ..Observation::default()
        };
        let mut scratch = vec![0.0; n];
        let mut sink = Sink { dudt: &mut scratch, jac: None };
        self.evaluate(t, y, &mut sink, Some(&mut o));
        o.front_position_m = y[0];
        o.mean_speed_mps = self.momentum.iter().map(|&(i, w)| w * y[i]).sum();
        o.mean_accel_mps2 = self.momentum.iter().map(|&(i, w)| w * dydt[i]).sum();
        o.kinetic_energy_j = (0..n).map(|i| 0.5 * self.m_eff[i] * y[n + i] * y[n + i]).sum();
        o
    }
    fn momentum_weights(&self) -> &[(usize, f64)] {
        &self.momentum
    }
    fn front_position_index(&self) -> usize {
        0
    }
    fn axle_counts(&self) -> Vec<usize> {
        self.cars.iter().map(|c| c.axles()).collect()
    }
}
