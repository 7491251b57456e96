//! The multibody longitudinal train of chapter 3 (eq 3.1–3.14).
//!
//! Per vehicle: carbody x, z, θ (eq 3.5); front and rear bogie x, z, θ (eq 3.11, 3.12); 2k
//! wheelsets with x and spin ω (eq 3.14), z tied to the rail. Vertical coordinates are
//! deviations from static equilibrium, so every spring starts at its static preload and
//! gravity drops out of the z equations (physics.md §1).

use super::forces::Sink;
use super::{ControllerObservation, Observation, TrainModel, WorkTerms};
use crate::engine::adhesion::Adhesion;
use crate::engine::adhesion::AdhesionAt;
use crate::engine::brakes::MotorKind;
use crate::engine::contact::{creep_force, CreepForce, Ellipse};
use crate::engine::control::calibration::CalibrationCurve;
use crate::engine::control::estimator::{self, Measurement, SlopeEstimator};
use crate::engine::control::mrac::{var, MracParams};
use crate::engine::control::{Arrangement, PidParams};
use crate::engine::coupler::CouplerParams;
use crate::engine::disturbance::{self, Target};
use crate::engine::resistance::RollingResistance;
use crate::engine::scenario::Control;
use crate::engine::scenario::{Scenario, GRAVITY_MPS2};
use crate::engine::solver::{Jacobian, System};
use crate::engine::track::Track;
use crate::engine::vehicle::{VehicleKind, VehicleParams};

// Local position indices within a vehicle; velocity indices are the same, then ω.
const XC: usize = 0;
const ZC: usize = 1;
const TC: usize = 2;
const fn xb(b: usize) -> usize {
    3 + 3 * b
}
const fn zb(b: usize) -> usize {
    4 + 3 * b
}
const fn tb(b: usize) -> usize {
    5 + 3 * b
}
const fn xw(q: usize) -> usize {
    9 + q
}

/// Absolute tolerance on a wheelset's forward speed and rim speed r0·ω at rtol 1e-6 (m/s).
/// Their difference is the creep slip, a few 0.01 m/s in service.
const WHEEL_VELOCITY_ATOL: f64 = 3e-4;

/// Number of energy-audit states when enabled: brakes, resistance, creep, dampers.
const AUDIT: usize = 4;

/// One vehicle's constants and its place in the state vector.
#[derive(Clone, Debug)]
struct Car {
    p: VehicleParams,
    nws: usize,
    p_off: usize,
    u_off: usize,
    /// Initial track position of the carbody centre (m).
    x0_m: f64,
    /// Static normal load of each axle (N).
    n0_n: f64,
    /// Static mass on each wheelset for the Davis formula (t).
    w_ws_t: f64,
    /// Aerodynamic coefficient D (N·s²/m²), zero without drag.
    drag: f64,
    /// The controller commanding each axle's dynamic brake, if closed loop.
    ctrl: Vec<Option<usize>>,
}

/// The closed-loop law every controller runs.
#[derive(Clone, Debug)]
enum Law {
    Mrac(MracParams),
    Pid(PidParams),
}

impl Law {
    /// Position-like and rate states per controller.
    fn sizes(&self) -> (usize, usize) {
        match self {
            Law::Mrac(m) => {
                (3, if matches!(m.measurement, Measurement::Estimated(_)) { 5 + estimator::var::STATES } else { 5 })
            }
            Law::Pid(_) => (0, 2),
        }
    }
    fn arrangement(&self) -> Arrangement {
        match self {
            Law::Mrac(m) => m.arrangement,
            Law::Pid(p) => p.arrangement,
        }
    }
}

/// One controller and its states. MRAC: positions [y_m, q₁, q₂], rates [ẏ_m, q̇₁, q̇₂, φ₁, φ₂],
/// and when it estimates S_T the estimator's filter stages, R and σ (see [`estimator`]).
/// PID: rates [∫e, filtered y_p].
#[derive(Clone, Debug)]
struct Ctrl {
    car: usize,
    /// The measured axle.
    q: usize,
    p_off: usize,
    u_off: usize,
}

/// Contact state of one axle with the partials of its creep force and normalized creep.
struct AxleContact {
    n_axle: f64,
    v: f64,
    om: f64,
    mu: AdhesionAt,
    cf: CreepForce,
    /// Columns of y: ẋ_q, ω_q, x_q, z_b, θ_b, ż_b, θ̇_b.
    cols: [usize; 7],
    d_force: [f64; 7],
    d_norm: [f64; 7],
    /// ∂N/∂(z_b, θ_b, ż_b, θ̇_b), the columns `cols[3..7]`.
    d_load: [f64; 4],
}

/// A controller's command this evaluation, with ∂u_sat/∂y as (column, value).
struct CtrlOut {
    u_sat: f64,
    d_usat: [(usize, f64); 10],
    obs: ControllerObservation,
}

impl Car {
    fn np(&self) -> usize {
        9 + self.nws
    }
    fn om(&self, q: usize) -> usize {
        9 + self.nws + q
    }
}

/// The chapter-3 model of a scenario.
pub struct FullModel {
    cars: Vec<Car>,
    ctrls: Vec<Ctrl>,
    law: Option<Law>,
    n_pos: usize,
    n: usize,
    rate: Vec<usize>,
    audit_off: Option<usize>,
    ellipse: Ellipse,
    /// The N/S_T calibration curve, when a controller estimates S_T.
    curve: Option<CalibrationCurve>,
    adhesion: Adhesion,
    track: Track,
    level: bool,
    coupler: CouplerParams,
    rolling: RollingResistance,
    scenario: Scenario,
    eps_coulomb: f64,
    momentum: Vec<(usize, f64)>,
    breakpoints: Vec<f64>,
}

impl FullModel {
    /// Lays out the state vector and fixes every constant.
    pub fn new(s: &Scenario) -> Self {
        let centres = s.vehicle_centres_m();
        let mut cars = Vec::with_capacity(s.vehicles.len());
        let (mut p_off, mut u_off) = (0, 0);
        for (v, &x0) in s.vehicles.iter().zip(&centres) {
            let nws = v.axles();
            let car = Car {
                p: v.clone(),
                nws,
                p_off,
                u_off,
                x0_m: x0,
                n0_n: v.static_axle_load_n(GRAVITY_MPS2),
                w_ws_t: v.total_mass_kg() / 1000.0 / nws as f64,
                drag: if s.model.aero_drag {
                    s.model.resistance.drag_coefficient_ns2_per_m2(v.drag_coefficient, v.frontal_area_m2)
                } else {
                    0.0
                },
                ctrl: vec![None; nws],
            };
            p_off += 9 + nws;
            u_off += 9 + 2 * nws;
            cars.push(car);
        }
        let mut ctrls = Vec::new();
        let law = match &s.braking.control {
            Control::Mrac(m) => Some(Law::Mrac(m.clone())),
            Control::Pid(p) => Some(Law::Pid(p.clone())),
            Control::Notch { .. } | Control::TorqueRamp { .. } => None,
        };
        if let Some(m) = &law {
            for (i, c) in cars.iter_mut().enumerate() {
                if c.p.kind != VehicleKind::Locomotive {
                    continue;
                }
                for q in 0..c.nws {
                    let k = match m.arrangement() {
                        Arrangement::PerAxle => {
                            ctrls.push(Ctrl { car: i, q, p_off: 0, u_off: 0 });
                            ctrls.len() - 1
                        }
                        Arrangement::FirstAxle => {
                            if q == 0 {
                                ctrls.push(Ctrl { car: i, q: 0, p_off: 0, u_off: 0 });
                            }
                            ctrls.len() - 1
                        }
                    };
                    c.ctrl[q] = Some(k);
                }
            }
        }
        let (ctrl_np, ctrl_nu) = law.as_ref().map(Law::sizes).unwrap_or((0, 0));
        for k in ctrls.iter_mut() {
            k.p_off = p_off;
            k.u_off = u_off;
            p_off += ctrl_np;
            u_off += ctrl_nu;
        }
        let n_pos = p_off;
        let audit_off = s.model.energy_audit.then_some(u_off);
        let n_u = u_off + if s.model.energy_audit { AUDIT } else { 0 };
        let mut rate = vec![0; n_pos];
        for c in &cars {
            for j in 0..c.np() {
                rate[c.p_off + j] = c.u_off + j;
            }
        }
        for k in &ctrls {
            for j in 0..ctrl_np {
                rate[k.p_off + j] = k.u_off + j;
            }
        }
        let mut momentum = Vec::new();
        let total: f64 = s.vehicles.iter().map(|v| v.total_mass_kg()).sum();
        for c in &cars {
            let base = n_pos + c.u_off;
            momentum.push((base + XC, c.p.carbody_mass_kg / total));
            for b in 0..2 {
                momentum.push((base + xb(b), c.p.bogie_mass_kg / total));
            }
            for q in 0..c.nws {
                momentum.push((base + xw(q), c.p.wheelset_mass_kg / total));
            }
        }
        let mut breakpoints: Vec<f64> = s.braking.application.breakpoints().to_vec();
        breakpoints.extend(s.adhesion.time_breakpoints());
        breakpoints.extend(s.model.disturbances.iter().flat_map(|d| d.switch_times_s.iter().copied()));
        let level = s.track.gradient_permille.iter().all(|r| r.1 == 0.0) && s.track.curves.is_empty();
        Self {
            cars,
            ctrls,
            law,
            n_pos,
            n: n_pos + n_u,
            rate,
            audit_off,
            ellipse: s.model.contact.ellipse(),
            curve: match &s.braking.control {
                Control::Mrac(MracParams { measurement, .. }) | Control::Pid(PidParams { measurement, .. })
                    if measurement.uses_curve() =>
                {
                    Some(CalibrationCurve::shipped())
                }
                _ => None,
            },
            adhesion: s.adhesion.clone(),
            track: s.track.clone(),
            level,
            coupler: s.model.coupler,
            rolling: s.model.resistance.rolling(),
            scenario: s.clone(),
            eps_coulomb: s.model.low_speed_mps / 10.0,
            momentum,
            breakpoints,
        }
    }

    /// Whether the controllers carry S_T estimator states.
    fn estimates_slope(&self) -> bool {
        matches!(&self.law, Some(Law::Mrac(m)) if matches!(m.measurement, Measurement::Estimated(_)))
    }

    fn v_low(&self) -> f64 {
        self.scenario.model.low_speed_mps
    }

    /// Disturbance factor on a parameter group at time t (1 without disturbances).
    fn dist(&self, target: Target, t: f64) -> f64 {
        disturbance::factor(&self.scenario.model.disturbances, target, t)
    }

    /// Torque the motor can give at spin ω (N·m, opposing rotation) and its dτ/dω.
    fn available_torque(&self, omega: f64, r0: f64) -> (f64, f64) {
        let b = &self.scenario.braking;
        match b.motor {
            MotorKind::Dc => {
                let (tq, dv) = b.dc.available_torque(omega * r0);
                (tq, dv * r0)
            }
            MotorKind::Ac => b.ac.available_torque(omega, r0),
        }
    }

    /// Contact of axle q of car c: normal load, creepage, μ, creep force and partials.
    fn axle_contact(&self, t: f64, y: &[f64], c: &Car, q: usize) -> AxleContact {
        let np = self.n_pos;
        let p = &c.p;
        let k = p.axles_per_bogie;
        let (b, j) = (q / k, q % k);
        let lam = p.axle_lever_m(j);
        let fp = self.dist(Target::PrimarySuspension, t);
        let (kzp, czp) = (2.0 * fp * p.primary_stiffness_z_n_per_m, 2.0 * fp * p.primary_damping_z_ns_per_m);
        let cols = [
            np + c.u_off + xw(q),
            np + c.u_off + c.om(q),
            c.p_off + xw(q),
            c.p_off + zb(b),
            c.p_off + tb(b),
            np + c.u_off + zb(b),
            np + c.u_off + tb(b),
        ];
        let rq = kzp * (y[cols[3]] + lam * y[cols[4]]) + czp * (y[cols[5]] + lam * y[cols[6]]);
        let n_axle = c.n0_n + rq;
        let (v, om) = (y[cols[0]], y[cols[1]]);
        let track_x = c.x0_m + p.wheelset_offset_m(q) + y[cols[2]];
        let mu = self.adhesion.at(t, track_x, v);
        // Chapter-6 disturbances of what the contact sees: creepage and normal load.
        let (fx, fn_) = (self.dist(Target::LongitudinalCreepage, t), self.dist(Target::NormalLoad, t));
        let (xi, dxi_v, dxi_w) = self.creepage(v, om, p.wheel_radius_m);
        let (xi, dxi_v, dxi_w) = (fx * xi, fx * dxi_v, fx * dxi_w);
        let cf = creep_force(&self.ellipse, xi, 0.5 * fn_ * n_axle, mu.mu);
        let dr = [fn_ * kzp, fn_ * kzp * lam, fn_ * czp, fn_ * czp * lam];
        let (fl, nl) = (0.5 * cf.d_force_d_load, 0.5 * cf.d_norm_d_load);
        let d_force = [
            cf.d_force_d_creepage * dxi_v + cf.d_force_d_mu * mu.d_speed,
            cf.d_force_d_creepage * dxi_w,
            cf.d_force_d_mu * mu.d_position,
            fl * dr[0],
            fl * dr[1],
            fl * dr[2],
            fl * dr[3],
        ];
        let d_norm = [
            cf.d_norm_d_creepage * dxi_v + cf.d_norm_d_mu * mu.d_speed,
            cf.d_norm_d_creepage * dxi_w,
            cf.d_norm_d_mu * mu.d_position,
            nl * dr[0],
            nl * dr[1],
            nl * dr[2],
            nl * dr[3],
        ];
        let d_load = [kzp, kzp * lam, czp, czp * lam];
        AxleContact { n_axle, v, om, mu, cf, cols, d_force, d_norm, d_load }
    }

    /// Evaluates every controller: rates into the sink, commands returned for the axles.
    fn controllers(&self, t: f64, y: &[f64], sink: &mut Sink) -> Vec<CtrlOut> {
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
    ) -> (AxleContact, f64, f64, f64) {
        let ac = self.axle_contact(t, y, &self.cars[k.car], k.q);
        let (uc, duc) = desired.at(ac.v);
        (ac, self.scenario.braking.application.factor(t), uc, duc)
    }

    fn pid_controllers(&self, p: &PidParams, t: f64, y: &[f64], sink: &mut Sink) -> Vec<CtrlOut> {
        use crate::engine::control::pid::var;
        let np = self.n_pos;
        self.ctrls
            .iter()
            .map(|k| {
                let (ac, app, uc, duc) = self.controller_inputs(k, t, y, &p.desired);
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
                }
            })
            .collect()
    }

    fn mrac_controllers(&self, m: &MracParams, t: f64, y: &[f64], sink: &mut Sink) -> Vec<CtrlOut> {
        let np = self.n_pos;
        self.ctrls
            .iter()
            .map(|k| {
                let (ac, app, uc, duc) = self.controller_inputs(k, t, y, &m.desired);
                let r0 = self.cars[k.car].p.wheel_radius_m;
                let est_off = np + k.u_off + 5;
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
                for j in 0..3 {
                    z[j] = y[k.p_off + j];
                }
                for j in 0..5 {
                    z[3 + j] = y[np + k.u_off + j];
                }
                z[var::R] = app * uc;
                z[var::YP] = yp;
                let r = m.rates_with(&z, sink.jac.is_some());
                // Column of each controller variable; R expands through the speed, y_p through
                // the contact (ideal) or the slope estimate.
                let col = |v: usize| if v < 3 { k.p_off + v } else { np + k.u_off + (v - 3) };
                let expand = |d: &[f64; var::N]| -> [(usize, f64); 16] {
                    let mut out = [(0usize, 0.0); 16];
                    for v in 0..8 {
                        out[v] = (col(v), d[v]);
                    }
                    out[8] = (ac.cols[0], d[var::R] * app * duc);
                    for i in 0..7 {
                        out[9 + i] = (yp_cols[i].0, d[var::YP] * yp_cols[i].1);
                    }
                    out
                };
                for i in 0..5 {
                    sink.apply(&[(k.u_off + i, 1.0)], r.rates[i], &expand(&r.partials[i]));
                }
                let du = expand(&r.d_usat);
                let mut d_usat = [(0usize, 0.0); 10];
                // u depends on φ₁, φ₂, r and y_p only.
                d_usat[0] = du[6];
                d_usat[1] = du[7];
                d_usat[2..10].copy_from_slice(&du[8..16]);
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
        let (_, dxi_v, dxi_w) = self.creepage(ac.v, ac.om, r0);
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
        ds[1] = a * g.d_creepage * fx * dxi_w;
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
        let off = self.n_pos + k.u_off + 5;
        let (xi, dxi_v, dxi_w) = self.creepage(ac.v, ac.om, r0);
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
            sink.apply(&[(k.u_off + 5 + i, 1.0)], rates[i], &partials);
        }
    }

    /// Air-brake torque (N·m, opposing rotation) with ∂/∂ω and ∂/∂V.
    fn air_torque(&self, v: f64, omega: f64, r0: f64) -> (f64, f64, f64) {
        match &self.scenario.braking.air_brake {
            None => (0.0, 0.0, 0.0),
            Some(ab) => {
                let (tq, dtq) = ab.schedule(v);
                let th = (omega * r0 / self.eps_coulomb).tanh();
                (tq * th, tq * (1.0 - th * th) * r0 / self.eps_coulomb, dtq * th)
            }
        }
    }

    /// Regularized creepage ξ = (V − r0ω)/√(V² + v_low²) with ∂ξ/∂V and ∂ξ/∂ω.
    fn creepage(&self, v: f64, omega: f64, r0: f64) -> (f64, f64, f64) {
        let vl = self.v_low();
        let d = (v * v + vl * vl).sqrt();
        let num = v - r0 * omega;
        (num / d, 1.0 / d - num * v / (d * d * d), -r0 / d)
    }

    /// Core evaluation shared by rates, Jacobian and observation.
    fn evaluate(&self, t: f64, y: &[f64], sink: &mut Sink, mut obs: Option<&mut Observation>) {
        let np = self.n_pos;
        let nc = self.cars.len();
        let mut power = WorkTerms::default();
        let ctrl_out = self.controllers(t, y, sink);
        if let Some(o) = obs.as_deref_mut() {
            o.controllers = ctrl_out.iter().map(|c| c.obs.clone()).collect();
        }
        for (i, c) in self.cars.iter().enumerate() {
            let p = &c.p;
            let pp = |j: usize| c.p_off + j; // y index of position j
            let uu = |j: usize| np + c.u_off + j; // y index of velocity j
            let ur = |j: usize| c.u_off + j; // row index (u block) of rate j
            let pos = |j: usize| y[pp(j)];
            let vel = |j: usize| y[uu(j)];
            let (mc, ic) = (p.carbody_mass_kg, p.carbody_pitch_inertia_kgm2);
            let (mb, ib) = (p.bogie_mass_kg, p.bogie_pitch_inertia_kgm2);
            let (mw, iw, r0) = (p.wheelset_mass_kg, p.wheelset_inertia_kgm2, p.wheel_radius_m);
            let (l1, h1, h2, h3) =
                (p.bogie_half_spacing_m, p.secondary_height_m, p.bogie_secondary_height_m, p.primary_height_m);
            let (kxs, cxs) = (2.0 * p.secondary_stiffness_x_n_per_m, 2.0 * p.secondary_damping_x_ns_per_m);
            let (kzs, czs) = (2.0 * p.secondary_stiffness_z_n_per_m, 2.0 * p.secondary_damping_z_ns_per_m);
            let fp = self.dist(Target::PrimarySuspension, t);
            let (kxp, cxp) = (2.0 * fp * p.primary_stiffness_x_n_per_m, 2.0 * fp * p.primary_damping_x_ns_per_m);
            let (kzp, czp) = (2.0 * fp * p.primary_stiffness_z_n_per_m, 2.0 * fp * p.primary_damping_z_ns_per_m);
            let k = p.axles_per_bogie;
            for b in 0..2 {
                let s = if b == 0 { 1.0 } else { -1.0 };
                // Secondary x, eq 3.2/3.6: F_b = 2k_xs(x_c − x_b) + 2c_xs(ẋ_c − ẋ_b).
                let e = pos(XC) - pos(xb(b));
                let ed = vel(XC) - vel(xb(b));
                let f = kxs * e + cxs * ed;
                sink.apply(
                    &[(ur(XC), -1.0 / mc), (ur(TC), h1 / ic), (ur(xb(b)), 1.0 / mb), (ur(tb(b)), h2 / ib)],
                    f,
                    &[(pp(XC), kxs), (pp(xb(b)), -kxs), (uu(XC), cxs), (uu(xb(b)), -cxs)],
                );
                power.dampers_j += cxs * ed * ed;
                // Secondary z: R_b = 2k_zs(z_c ± l1θ_c − z_b) + 2c_zs(…).
                let e = pos(ZC) + s * l1 * pos(TC) - pos(zb(b));
                let ed = vel(ZC) + s * l1 * vel(TC) - vel(zb(b));
                let f = kzs * e + czs * ed;
                sink.apply(
                    &[(ur(ZC), -1.0 / mc), (ur(TC), -s * l1 / ic), (ur(zb(b)), 1.0 / mb)],
                    f,
                    &[
                        (pp(ZC), kzs),
                        (pp(TC), kzs * s * l1),
                        (pp(zb(b)), -kzs),
                        (uu(ZC), czs),
                        (uu(TC), czs * s * l1),
                        (uu(zb(b)), -czs),
                    ],
                );
                power.dampers_j += czs * ed * ed;
                for j in 0..k {
                    let q = b * k + j;
                    let lam = p.axle_lever_m(j);
                    // Primary x, eq 3.10: F_ws = 2k_xps(x_b − x_q) + 2c_xps(ẋ_b − ẋ_q); every
                    // wheelset's force acts at h3 on the bogie pitch (physics.md §1).
                    let e = pos(xb(b)) - pos(xw(q));
                    let ed = vel(xb(b)) - vel(xw(q));
                    let f = kxp * e + cxp * ed;
                    sink.apply(
                        &[(ur(xb(b)), -1.0 / mb), (ur(tb(b)), h3 / ib), (ur(xw(q)), 1.0 / mw)],
                        f,
                        &[(pp(xb(b)), kxp), (pp(xw(q)), -kxp), (uu(xb(b)), cxp), (uu(xw(q)), -cxp)],
                    );
                    power.dampers_j += cxp * ed * ed;
                    // Primary z: R_q = 2k_zps(z_b + λθ_b) + 2c_zps(ż_b + λθ̇_b), z_ws = 0.
                    let ez = pos(zb(b)) + lam * pos(tb(b));
                    let ezd = vel(zb(b)) + lam * vel(tb(b));
                    let rq = kzp * ez + czp * ezd;
                    let r_partials =
                        [(pp(zb(b)), kzp), (pp(tb(b)), kzp * lam), (uu(zb(b)), czp), (uu(tb(b)), czp * lam)];
                    sink.apply(&[(ur(zb(b)), -1.0 / mb), (ur(tb(b)), -lam / ib)], rq, &r_partials);
                    power.dampers_j += czp * ezd * ezd;
                    // Wheelset, eq 3.13/3.14: N = N0 + R_q; creep on both wheels.
                    let ac = self.axle_contact(t, y, c, q);
                    let (v, om) = (ac.v, ac.om);
                    let cf = ac.cf;
                    let omr = ur(c.om(q));
                    let creep_partials: [(usize, f64); 7] = std::array::from_fn(|i| (ac.cols[i], ac.d_force[i]));
                    sink.apply(&[(ur(xw(q)), 2.0 / mw), (omr, -2.0 * r0 / iw)], cf.force_n, &creep_partials);
                    // Creep power on translation and spin: 2F(V − r0ω) ≤ 0.
                    power.creep_j -= 2.0 * cf.force_n * (v - r0 * om);
                    // Rolling resistance, eq 4.3 / AREMA, once per wheelset (M_rr = 0).
                    let (frr, dfrr) = self.rolling.force(c.w_ws_t, v, self.eps_coulomb);
                    sink.apply(&[(ur(xw(q)), -1.0 / mw)], frr, &[(uu(xw(q)), dfrr)]);
                    power.resistance_j += frr * v;
                    // Brake torques on the spin equation.
                    let (tab, dtab_w, dtab_v) = self.air_torque(v, om, r0);
                    let om_col = np + c.u_off + c.om(q);
                    let ftq = self.dist(Target::BrakingTorque, t);
                    let ramp = match self.scenario.braking.control {
                        Control::TorqueRamp { rate_nm_per_s } => {
                            Some(rate_nm_per_s * (t - self.scenario.braking.application.delay_s).max(0.0))
                        }
                        _ => None,
                    };
                    let tdb = match (p.kind, c.ctrl[q], self.scenario.braking.control.notch_fraction()) {
                        (VehicleKind::Locomotive, None, None) if ramp.is_some() => {
                            // Signed to oppose rotation, smoothly through standstill like the air brake.
                            let th = (om * r0 / self.eps_coulomb).tanh();
                            let tq = ramp.unwrap_or(0.0);
                            sink.apply(
                                &[(omr, -1.0 / iw)],
                                tq * th + tab,
                                &[(om_col, tq * (1.0 - th * th) * r0 / self.eps_coulomb + dtab_w), (uu(xw(q)), dtab_v)],
                            );
                            tq * th
                        }
                        (VehicleKind::Locomotive, Some(k), _) => {
                            let (avail, davail) = self.available_torque(om, r0);
                            let (avail, davail) = (ftq * avail, ftq * davail);
                            let out = &ctrl_out[k];
                            let mut partials = [(0usize, 0.0); 12];
                            partials[0] = (om_col, out.u_sat * davail + dtab_w);
                            partials[1] = (uu(xw(q)), dtab_v);
                            for (dst, &(col, d)) in partials[2..].iter_mut().zip(&out.d_usat) {
                                *dst = (col, d * avail);
                            }
                            sink.apply(&[(omr, -1.0 / iw)], out.u_sat * avail + tab, &partials);
                            out.u_sat * avail
                        }
                        (VehicleKind::Locomotive, None, Some(p_notch)) => {
                            let (avail, davail) = self.available_torque(om, r0);
                            let (avail, davail) = (ftq * avail, ftq * davail);
                            let cmd = self.scenario.braking.application.factor(t) * p_notch;
                            sink.apply(
                                &[(omr, -1.0 / iw)],
                                cmd * avail + tab,
                                &[(om_col, cmd * davail + dtab_w), (uu(xw(q)), dtab_v)],
                            );
                            cmd * avail
                        }
                        _ => {
                            sink.apply(&[(omr, -1.0 / iw)], tab, &[(om_col, dtab_w), (uu(xw(q)), dtab_v)]);
                            0.0
                        }
                    };
                    power.brakes_j += (tdb + tab) * om;
                    if let Some(o) = obs.as_deref_mut() {
                        o.normalized_creep[i][q] = cf.normalized;
                        o.creepage[i][q] = (v - r0 * om) / v.abs().max(self.v_low());
                        o.axle_load_n[i][q] = ac.n_axle;
                        o.axle_speed_mps[i][q] = v;
                        o.mu[i][q] = ac.mu.mu;
                        o.dynamic_torque_nm[i][q] = tdb;
                        o.air_torque_nm[i][q] = tab;
                        if i == 0 && q == 0 {
                            let b = &self.scenario.braking;
                            match b.motor {
                                MotorKind::Dc => o.motor_current_a = Some(tdb / b.dc.axle_torque_per_amp()),
                                MotorKind::Ac => {
                                    o.excitation_frequency_hz = Some(b.ac.excitation_frequency_hz(tdb, om))
                                }
                            }
                        }
                    }
                }
            }
            // Aerodynamic drag on the carbody (eq 3.1, 4.5).
            if c.drag > 0.0 {
                let v = vel(XC);
                sink.apply(&[(ur(XC), -1.0 / mc)], c.drag * v * v.abs(), &[(uu(XC), 2.0 * c.drag * v.abs())]);
                power.resistance_j += c.drag * v * v.abs() * v;
            }
            // Grade and curvature under each body.
            if !self.level {
                let mut body = |j: usize, offset: f64, m: f64, sink: &mut Sink| {
                    let (f, df) = self.track.force_at(c.x0_m + offset + pos(j), m, GRAVITY_MPS2);
                    sink.apply(&[(ur(j), -1.0 / m)], f, &[(pp(j), df)]);
                    power.resistance_j += f * vel(j);
                };
                body(XC, 0.0, mc, sink);
                body(xb(0), l1, mb, sink);
                body(xb(1), -l1, mb, sink);
                for q in 0..c.nws {
                    body(xw(q), p.wheelset_offset_m(q), mw, sink);
                }
            }
            // Coupler to the next carbody (eq 3.7/3.8), pitching both at h4.
            if i + 1 < nc {
                let d_car = &self.cars[i + 1];
                let pn = |j: usize| d_car.p_off + j;
                let un = |j: usize| np + d_car.u_off + j;
                let d = pos(XC) - y[pn(XC)];
                let dd = vel(XC) - y[un(XC)];
                let mut cp = self.coupler.force(d, dd);
                let fc = self.dist(Target::CouplerStiffnessAndDamping, t);
                if fc != 1.0 {
                    // Stiffness and damping scale together, so the force and its partials do.
                    cp.force_n *= fc;
                    cp.d_disp *= fc;
                    cp.d_rate *= fc;
                    cp.damper_power_w *= fc;
                    cp.elastic_energy_j *= fc;
                }
                let dp = &d_car.p;
                sink.apply(
                    &[
                        (ur(XC), -1.0 / mc),
                        (ur(TC), p.coupler_height_m / ic),
                        (d_car.u_off + XC, 1.0 / dp.carbody_mass_kg),
                        (d_car.u_off + TC, -dp.coupler_height_m / dp.carbody_pitch_inertia_kgm2),
                    ],
                    cp.force_n,
                    &[(pp(XC), cp.d_disp), (pn(XC), -cp.d_disp), (uu(XC), cp.d_rate), (un(XC), -cp.d_rate)],
                );
                power.dampers_j += cp.damper_power_w;
                if let Some(o) = obs.as_deref_mut() {
                    o.coupler_force_n[i] = cp.force_n;
                }
            }
        }
        if let Some(a) = self.audit_off {
            sink.dudt[a] += power.brakes_j;
            sink.dudt[a + 1] += power.resistance_j;
            sink.dudt[a + 2] += power.creep_j;
            sink.dudt[a + 3] += power.dampers_j;
        }
    }

    fn energies(&self, y: &[f64]) -> (f64, f64) {
        let np = self.n_pos;
        let (mut ke, mut pe) = (0.0, 0.0);
        for (i, c) in self.cars.iter().enumerate() {
            let p = &c.p;
            let pos = |j: usize| y[c.p_off + j];
            let vel = |j: usize| y[np + c.u_off + j];
            ke += 0.5 * p.carbody_mass_kg * (vel(XC).powi(2) + vel(ZC).powi(2))
                + 0.5 * p.carbody_pitch_inertia_kgm2 * vel(TC).powi(2);
            for b in 0..2 {
                ke += 0.5 * p.bogie_mass_kg * (vel(xb(b)).powi(2) + vel(zb(b)).powi(2))
                    + 0.5 * p.bogie_pitch_inertia_kgm2 * vel(tb(b)).powi(2);
                let s = if b == 0 { 1.0 } else { -1.0 };
                pe += p.secondary_stiffness_x_n_per_m * (pos(XC) - pos(xb(b))).powi(2);
                pe += p.secondary_stiffness_z_n_per_m
                    * (pos(ZC) + s * p.bogie_half_spacing_m * pos(TC) - pos(zb(b))).powi(2);
                for j in 0..p.axles_per_bogie {
                    let q = b * p.axles_per_bogie + j;
                    pe += p.primary_stiffness_x_n_per_m * (pos(xb(b)) - pos(xw(q))).powi(2);
                    pe += p.primary_stiffness_z_n_per_m * (pos(zb(b)) + p.axle_lever_m(j) * pos(tb(b))).powi(2);
                }
            }
            for q in 0..c.nws {
                ke += 0.5 * p.wheelset_mass_kg * vel(xw(q)).powi(2)
                    + 0.5 * p.wheelset_inertia_kgm2 * y[np + c.u_off + c.om(q)].powi(2);
            }
            if i + 1 < self.cars.len() {
                let d = &self.cars[i + 1];
                pe += self.coupler.force(pos(XC) - y[d.p_off + XC], 0.0).elastic_energy_j;
            }
        }
        (ke, pe)
    }
}

/// How close to a μ step (m) an axle must land to be moved onto it.
const SNAP_M: f64 = 1e-6;

impl FullModel {
    /// Axles whose crossing of a μ step along the track is an event: those carrying brake
    /// force (the locomotives', and every axle once the air brake acts). An unbraked axle's
    /// creep force hardly depends on μ, so its crossings are left to the error control.
    fn event_axles<'a>(&'a self, y: &'a [f64]) -> impl Iterator<Item = (&'a Car, usize, f64)> + 'a {
        let air_below = self.scenario.braking.air_brake.map(|a| a.on_below_kmh / 3.6).unwrap_or(0.0);
        let np = self.n_pos;
        self.cars.iter().flat_map(move |c| {
            (0..c.nws).filter_map(move |q| {
                let v = y[np + c.u_off + xw(q)];
                (c.p.kind == VehicleKind::Locomotive || v < air_below).then_some((c, q, v))
            })
        })
    }

    fn distance_table(&self) -> Option<&crate::engine::adhesion::Table> {
        match &self.adhesion {
            Adhesion::ByDistance(t) => Some(t),
            _ => None,
        }
    }
}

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
    fn eval(&self, t: f64, y: &[f64], dudt: &mut [f64], jac: Option<&mut Jacobian>) {
        dudt.iter_mut().for_each(|v| *v = 0.0);
        let mut sink = Sink { dudt, jac };
        self.evaluate(t, y, &mut sink, None);
    }
    fn elimination_order(&self) -> Vec<usize> {
        let mut order = Vec::with_capacity(self.n - self.n_pos);
        for (i, c) in self.cars.iter().enumerate() {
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
            order.extend([c.u_off + XC, c.u_off + ZC, c.u_off + TC]);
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
                let (pa, va) = match j {
                    XC => (1e-4, 1e-5),
                    3 | 6 => (1e-4, 1e-4),
                    ZC | 4 | 7 => (1e-6, 1e-5),
                    TC | 5 | 8 => (1e-6, 1e-5),
                    _ => (1e-4, WHEEL_VELOCITY_ATOL),
                };
                a[c.p_off + j] = pa * s;
                a[np + c.u_off + j] = va * s;
            }
            for q in 0..c.nws {
                a[np + c.u_off + c.om(q)] = WHEEL_VELOCITY_ATOL / c.p.wheel_radius_m * s;
            }
        }
        for k in &self.ctrls {
            match &self.law {
                Some(Law::Mrac(_)) => {
                    for j in 0..3 {
                        a[k.p_off + j] = 1e-5 * s;
                    }
                    for j in 0..3 {
                        a[np + k.u_off + j] = 1e-4 * s;
                    }
                    // φ₁, φ₂ matter only through u = φ₁r − φ₂y_p: 1e-3 is 0.1 % of the command.
                    for j in 3..5 {
                        a[np + k.u_off + j] = 1e-3 * s;
                    }
                    if self.estimates_slope() {
                        // Filtered creep torque (N·m), creepage (about 1e-3), load (N), the mean
                        // square creepage rate and σ (about 50; 1e-3 of σ is 1e-5 of y_p at the
                        // target).
                        use estimator::var::*;
                        let e = np + k.u_off + 5;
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
        self.breakpoints.clone()
    }
    fn next_state_event(&self, _t: f64, y: &[f64], dydt: &[f64], h: f64) -> Option<f64> {
        let table = self.distance_table()?;
        let np = self.n_pos;
        let mut first: Option<f64> = None;
        for (c, q, v) in self.event_axles(y) {
            let s = c.x0_m + c.p.wheelset_offset_m(q) + y[c.p_off + xw(q)];
            let i = table.rows.partition_point(|r| r.0 <= s + 1e-9);
            let Some(&(b, _)) = table.rows.get(i) else { continue };
            // s + v·τ + a·τ²/2 = b, the smaller positive root, in the stable form.
            let a = dydt[np + c.u_off + xw(q)];
            let gap = b - s;
            let disc = v * v + 2.0 * a * gap;
            if disc < 0.0 || v <= 0.0 {
                continue;
            }
            let tau = 2.0 * gap / (v + disc.sqrt());
            if tau > 0.0 && tau <= h && first.is_none_or(|f| tau < f) {
                first = Some(tau);
            }
        }
        first.map(|tau| _t + tau)
    }

    fn snap_to_event(&self, y: &mut [f64]) {
        let Some(table) = self.distance_table() else { return };
        let mut moves = Vec::new();
        for (c, q, _) in self.event_axles(y) {
            let s = c.x0_m + c.p.wheelset_offset_m(q) + y[c.p_off + xw(q)];
            let i = table.rows.partition_point(|r| r.0 <= s);
            if let Some(&(b, _)) = table.rows.get(i) {
                if b - s < SNAP_M {
                    moves.push((c.p_off + xw(q), b - s + 1e-9));
                }
            }
        }
        for (idx, d) in moves {
            y[idx] += d;
        }
    }

    fn depends_on_time(&self, t0: f64, t1: f64) -> bool {
        let app = self.scenario.braking.application;
        let ramp = (t1 > app.delay_s && t0 < app.delay_s + app.ramp_s)
            || matches!(self.scenario.braking.control, Control::TorqueRamp { .. });
        let table = matches!(&self.adhesion, Adhesion::ByTime(tb) if tb.interpolation == crate::engine::adhesion::Interpolation::Linear);
        ramp || table
    }
}

impl TrainModel for FullModel {
    fn initial_state(&self) -> Vec<f64> {
        let v0 = self.scenario.initial_speed_mps;
        let mut y = vec![0.0; self.n];
        let np = self.n_pos;
        for c in &self.cars {
            let base = np + c.u_off;
            y[base + XC] = v0;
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
                y[np + k.u_off + 3] = m.initial_phi1;
                y[np + k.u_off + 4] = m.initial_phi2;
                if let (Some(curve), true) = (&self.curve, self.estimates_slope()) {
                    // No torque, no creep, the wheel rolling at the train's speed, and the
                    // slope of the linear creep region: the table's first row.
                    use estimator::var::*;
                    let r0 = self.cars[k.car].p.wheel_radius_m;
                    let e = np + k.u_off + 5;
                    y[e + N1] = self.cars[k.car].n0_n;
                    y[e + N2] = y[e + N1];
                    y[e + SIGMA] = 1.0 / (r0 * curve.first_ratio_per_m());
                }
            }
        }
        y
    }

    fn observe_into(&self, t: f64, y: &[f64], dydt: &[f64], o: &mut Observation) {
        if o.normalized_creep.len() != self.cars.len() {
            *o = Observation::for_consist(&self.axle_counts());
        }
        let mut scratch = vec![0.0; self.n - self.n_pos];
        let mut sink = Sink { dudt: &mut scratch, jac: None };
        self.evaluate(t, y, &mut sink, Some(o));
        o.front_position_m = y[self.front_position_index()];
        o.mean_speed_mps = self.momentum.iter().map(|&(i, w)| w * y[i]).sum();
        o.mean_accel_mps2 = self.momentum.iter().map(|&(i, w)| w * dydt[i]).sum();
        let (ke, pe) = self.energies(y);
        o.kinetic_energy_j = ke;
        o.elastic_energy_j = pe;
        if let Some(a) = self.audit_off {
            let b = self.n_pos + a;
            o.work_j =
                Some(WorkTerms { brakes_j: y[b], resistance_j: y[b + 1], creep_j: y[b + 2], dampers_j: y[b + 3] });
        }
    }

    fn momentum_weights(&self) -> &[(usize, f64)] {
        &self.momentum
    }

    fn front_position_index(&self) -> usize {
        self.cars[0].p_off + XC
    }

    fn axle_counts(&self) -> Vec<usize> {
        self.cars.iter().map(|c| c.nws).collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::engine::adhesion::{Interpolation, Table};
    use crate::engine::coupler::CouplerLaw;
    use crate::engine::track::Curve;

    /// A scenario that switches on every term: slack couplers, grade and curve, μ linear in
    /// distance, DC in its fade region, air brake on its ramp, energy audit.
    fn busy_scenario() -> Scenario {
        let mut v =
            vec![VehicleParams::locomotive_sd90mac(), VehicleParams::wagon_loaded(), VehicleParams::wagon_empty()];
        v[2].carbody_mass_kg = 40_000.0;
        let mut s = Scenario::seed_notch(v, 10.0, 0.2, 2);
        s.adhesion = Adhesion::ByDistance(Table {
            rows: vec![(-200.0, 0.15), (200.0, 0.3)],
            interpolation: Interpolation::Linear,
        });
        s.track = Track {
            gradient_permille: vec![(-100.0, 2.0), (100.0, -6.0)],
            curves: vec![Curve { from_m: -500.0, to_m: 500.0, radius_m: 400.0 }],
        };
        s.model.coupler.law = CouplerLaw::Slack { slack_m: 0.03 };
        s.model.energy_audit = true;
        // Every chapter-6 disturbance, flipped at 2 s, so the Jacobian is checked scaled.
        s.model.disturbances = [
            Target::CouplerStiffnessAndDamping,
            Target::PrimarySuspension,
            Target::LongitudinalCreepage,
            Target::NormalLoad,
            Target::BrakingTorque,
        ]
        .into_iter()
        .map(|target| crate::engine::disturbance::Disturbance { target, amplitude: 0.2, switch_times_s: vec![2.0] })
        .collect();
        s
    }

    fn perturbed_state(m: &FullModel) -> Vec<f64> {
        let mut y = m.initial_state();
        let mut seed = 7u64;
        let mut rnd = || {
            seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            ((seed >> 33) as f64 / (1u64 << 31) as f64) - 0.5
        };
        let np = m.n_pos;
        for c in &m.cars {
            for j in 0..c.np() {
                let (dp, dv) = match j {
                    XC | 3 | 6 => (0.05, 0.05),
                    _ if j >= 9 => (0.05, 0.05),
                    _ => (1e-4, 1e-3),
                };
                y[c.p_off + j] += dp * rnd();
                y[np + c.u_off + j] += dv * rnd();
            }
            for q in 0..c.nws {
                // Wheels a little slower than their axles: braking creepage of a few 1e-3.
                let v = y[np + c.u_off + xw(q)];
                y[np + c.u_off + c.om(q)] = v * (1.0 - 0.003 * (1.0 + rnd())) / c.p.wheel_radius_m;
            }
        }
        // Keep the couplers clear of the dead-band edges (and inside buff).
        for i in 0..m.cars.len() {
            y[m.cars[i].p_off + XC] = -0.05 * i as f64;
        }
        y
    }

    #[test]
    fn analytic_jacobian_matches_finite_differences() {
        let s = busy_scenario();
        let m = FullModel::new(&s);
        let y = perturbed_state(&m);
        check_jacobian(&m, &y, 3.0);
    }

    fn check_jacobian(m: &FullModel, y: &[f64], t: f64) {
        let y = y.to_vec();
        let (n, np) = (m.n, m.n_pos);
        let nu = n - np;
        let mut jac = Jacobian::default();
        let mut f = vec![0.0; nu];
        jac.begin();
        m.eval(t, &y, &mut f, Some(&mut jac));
        jac.finish();
        let mut dense = vec![vec![0.0; n]; nu];
        for k in 0..jac.vals.len() {
            dense[jac.rows[k] as usize][jac.cols[k] as usize] += jac.vals[k];
        }
        let (mut fp, mut fm) = (vec![0.0; nu], vec![0.0; nu]);
        let mut worst: f64 = 0.0;
        for col in 0..n {
            let h = 1e-7 * y[col].abs().max(1e-2);
            let mut yp = y.clone();
            yp[col] += h;
            let mut ym = y.clone();
            ym[col] -= h;
            m.eval(t, &yp, &mut fp, None);
            m.eval(t, &ym, &mut fm, None);
            // The audit rows integrate powers that feed nothing back; they are left out of the
            // Jacobian on purpose (their accuracy is held by the energy-balance test).
            let audit = m.audit_off.unwrap_or(nu);
            for row in 0..audit {
                let fd = (fp[row] - fm[row]) / (2.0 * h);
                let a = dense[row][col];
                // Relative 1e-4 on the entry, plus an absolute floor of 1e-6 of the row's
                // largest entry (round-off of central differences on 1e9 N/m couplers).
                let row_scale = dense[row].iter().fold(0.0f64, |s, v| s.max(v.abs()));
                let tol = 1e-4 * a.abs().max(fd.abs()) + 1e-6 * row_scale;
                let e = (fd - a).abs();
                worst = worst.max(e / tol.max(1e-300));
                assert!(e <= tol, "J[{row}][{col}]: analytic {a:e}, finite difference {fd:e}");
            }
        }
        println!("worst error/tolerance {worst:.3}");
    }

    #[test]
    fn analytic_jacobian_matches_finite_differences_under_mrac() {
        let estimated = Measurement::Estimated(SlopeEstimator::default());
        for (arrangement, measurement) in [
            (Arrangement::PerAxle, Measurement::Ideal),
            (Arrangement::FirstAxle, Measurement::Ideal),
            (Arrangement::PerAxle, estimated),
            (Arrangement::FirstAxle, estimated),
            (Arrangement::PerAxle, Measurement::Calibrated),
            (Arrangement::FirstAxle, Measurement::Calibrated),
        ] {
            let mut s = busy_scenario();
            s.braking.control = Control::Mrac(MracParams { arrangement, measurement, ..MracParams::default() });
            s.braking.motor = MotorKind::Ac;
            let m = FullModel::new(&s);
            let mut y = perturbed_state(&m);
            for (i, k) in m.ctrls.iter().enumerate() {
                // Mid-adaptation controller states, command inside (0, 1).
                y[k.p_off] = 0.4 + 0.01 * i as f64;
                y[k.p_off + 1] = 0.02;
                y[k.p_off + 2] = 0.015;
                y[m.n_pos + k.u_off] = 0.1;
                y[m.n_pos + k.u_off + 1] = -0.05;
                y[m.n_pos + k.u_off + 2] = 0.03;
                y[m.n_pos + k.u_off + 3] = 0.9;
                y[m.n_pos + k.u_off + 4] = 0.1;
                if m.estimates_slope() {
                    // An estimator while excited: filters lagging their inputs, σ mid-range.
                    use estimator::var::*;
                    let e = m.n_pos + k.u_off + 5;
                    let c = &m.cars[k.car];
                    y[e + C1] = 2.0e4;
                    y[e + C2] = 1.9e4;
                    y[e + X1] = 4.0e-4;
                    y[e + X2] = 3.9e-4;
                    y[e + N1] = c.n0_n * 1.01;
                    y[e + N2] = c.n0_n;
                    y[e + R] = 1e-5;
                    y[e + SIGMA] = 70.0 + i as f64;
                }
            }
            check_jacobian(&m, &y, 3.0);
        }
    }

    #[test]
    fn analytic_jacobian_matches_finite_differences_under_pid() {
        for measurement in [Measurement::Ideal, Measurement::Calibrated] {
            let mut s = busy_scenario();
            s.braking.control = Control::Pid(PidParams { measurement, ..PidParams::default() });
            let m = FullModel::new(&s);
            let mut y = perturbed_state(&m);
            for k in &m.ctrls {
                y[m.n_pos + k.u_off] = 0.004;
                y[m.n_pos + k.u_off + 1] = 0.3;
            }
            check_jacobian(&m, &y, 3.0);
        }
    }

    #[test]
    fn elimination_order_is_a_permutation() {
        let mut s = busy_scenario();
        s.braking.control = Control::Mrac(MracParams::default());
        let m = FullModel::new(&s);
        let mut o = m.elimination_order();
        o.sort_unstable();
        assert_eq!(o, (0..m.n - m.n_pos).collect::<Vec<_>>());
    }

    #[test]
    fn starts_in_static_equilibrium() {
        // Without brakes and on level track, nothing but rolling resistance acts at t = 0:
        // vertical and pitch accelerations vanish.
        let mut s = busy_scenario();
        s.track = Track::default();
        s.braking.air_brake = None;
        s.initial_speed_mps = 20.0;
        let m = FullModel::new(&s);
        let y = m.initial_state();
        let mut f = vec![0.0; m.n - m.n_pos];
        m.eval(0.0, &y, &mut f, None);
        for c in &m.cars {
            for j in [ZC, TC, zb(0), tb(0), zb(1), tb(1)] {
                assert!(f[c.u_off + j].abs() < 1e-9, "state {j} accelerates: {}", f[c.u_off + j]);
            }
        }
    }
}
