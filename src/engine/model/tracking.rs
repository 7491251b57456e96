//! The locomotives' dynamic brake where a model has no wheel-spin states: the reduced and the
//! rigid fidelity. A closed-loop controller (MRAC, or a PID reduced like it) becomes ideal
//! tracking of its reference model: the axle's total creep force follows y_m·μN, the motor
//! giving what the air brake leaves, within its limit. A fixed notch or a torque ramp asks its
//! torque directly. The reference model's two states per locomotive are the model's; where they
//! sit in y is the caller's ([`RefCols`]).

use super::forces::Sink;
use super::lumped::{tau_for, DynamicBrake, Wheel};
use super::{ControllerObservation, Observation};
use crate::engine::brakes::MotorKind;
use crate::engine::contact::{normalized_creep, Ellipse};
use crate::engine::control::calibration::CalibrationCurve;
use crate::engine::control::Measurement;
use crate::engine::control::MracParams;
use crate::engine::scenario::Control;
use crate::engine::scenario::{Scenario, GRAVITY_MPS2};
use crate::engine::smooth::{smax, smin, CORNER};
use crate::engine::table::Table;
use crate::engine::vehicle::{VehicleKind, VehicleParams};

/// Where one locomotive's reference model sits in y and in the rates.
#[derive(Clone, Copy, Debug)]
pub struct RefCols {
    /// Column of y_m in y.
    pub ym: usize,
    /// Column of ẏm in y.
    pub ymd: usize,
    /// Row of ÿm in the u block.
    pub row: usize,
}

/// One vehicle as its dynamic brake reads it at one (t, y).
#[derive(Clone, Copy)]
pub struct Braked<'a> {
    /// Its index in the consist.
    pub i: usize,
    /// Its parameters.
    pub p: &'a VehicleParams,
    /// Its static axle load (N).
    pub n0_n: f64,
    /// Column of its speed in y.
    pub v_col: usize,
    /// Its reference model's columns, under a closed-loop controller.
    pub rc: Option<RefCols>,
    /// The wheel–rail conditions and friction brakes it meets.
    pub w: &'a Wheel,
}

/// Every locomotive's dynamic brake and reference model of one scenario.
pub struct TrackingBrakes {
    /// Reference-model index of each vehicle, for locomotives under MRAC.
    ctrl_of: Vec<Option<usize>>,
    n_ctrl: usize,
    mrac: Option<MracParams>,
    /// Per vehicle, for locomotives whose controller reads y_p through the N/S_T table: the
    /// true F_cr/(μN) at which the reading equals a given value (see [`Reading`]).
    reading: Vec<Option<Reading>>,
}

impl TrackingBrakes {
    /// The locomotives' brakes of a scenario whose contact ellipse is `ellipse`: a reference
    /// model for each locomotive under a closed-loop controller that has a motor to command
    /// ([`crate::engine::scenario::Braking::controls_motors`]).
    pub fn new(s: &Scenario, ellipse: &Ellipse) -> Self {
        // A PID is reduced like the MRAC, to ideal tracking of its target: a reference model
        // with the same u_c(v) (its target is r itself, so the model's lag is the only
        // difference, well inside the 2 % the reduction is held to).
        let mrac = match &s.braking.control {
            Control::Mrac(m) => Some(m.clone()),
            Control::Pid(p) => Some(MracParams { desired: p.desired, ..MracParams::default() }),
            Control::Notch { .. } | Control::TorqueRamp { .. } => None,
        };
        let mut n_ctrl = 0;
        let ctrl_of: Vec<Option<usize>> = s
            .vehicles
            .iter()
            .map(|v| {
                let controlled = mrac.is_some() && s.braking.controls_motors();
                (controlled && v.kind == VehicleKind::Locomotive).then(|| {
                    n_ctrl += 1;
                    n_ctrl - 1
                })
            })
            .collect();
        let measurement = match &s.braking.control {
            Control::Mrac(m) => m.measurement,
            Control::Pid(p) => p.measurement,
            _ => Measurement::Ideal,
        };
        // The reading gives the dynamic brake's force and the observed controller signals: a
        // distance-only run without a dynamic brake asks for neither (the rigid model does not
        // observe its controllers there), and each reading is 400 inversions of Kalker's law
        // (a tenth of such a run).
        let read = s.braking.dynamic_brake || !s.output.distance_only;
        let curve = (measurement.uses_curve() && read).then(CalibrationCurve::shipped);
        // A reading depends on the locomotive only through its axle load and wheel radius:
        // one per kind, cloned to the others (each is 400 inversions of Kalker's law, and a
        // rigid run builds them for every sample).
        let mut kinds: Vec<((f64, f64), usize)> = Vec::new();
        let mut reading: Vec<Option<Reading>> = Vec::with_capacity(s.vehicles.len());
        for (i, (v, k)) in s.vehicles.iter().zip(&ctrl_of).enumerate() {
            let r = match (k, &curve) {
                (Some(_), Some(c)) => {
                    let kind = (v.static_axle_load_n(GRAVITY_MPS2), v.wheel_radius_m);
                    match kinds.iter().find(|(k, _)| *k == kind) {
                        Some(&(_, j)) => reading[j].clone(),
                        None => {
                            kinds.push((kind, i));
                            Some(Reading::new(c, ellipse, kind.0, kind.1))
                        }
                    }
                }
                _ => None,
            };
            reading.push(r);
        }
        Self { ctrl_of, n_ctrl, mrac, reading }
    }

    /// Reference models (one per locomotive under a closed-loop controller).
    pub fn n_ctrl(&self) -> usize {
        self.n_ctrl
    }

    /// The reference model of vehicle i, if it has one.
    pub fn controller_of(&self, i: usize) -> Option<usize> {
        self.ctrl_of[i]
    }

    /// Dynamic-brake torque a locomotive axle can give at speed v (N·m) and d/dv.
    pub fn available(s: &Scenario, v: f64, r0: f64) -> (f64, f64) {
        let b = &s.braking;
        if !b.dynamic_brake {
            return (0.0, 0.0);
        }
        match b.motor {
            MotorKind::Dc => b.dc.available_torque(v),
            MotorKind::Ac => {
                let (a, dw) = b.ac.available_torque(v / r0, r0);
                (a, dw / r0)
            }
        }
    }

    /// The dynamic brake per axle of vehicle `b` at time t, zero on a wagon; under a
    /// closed-loop controller its reference model at `b.rc` (y_m, ẏm read from y) gets its
    /// rates in `sink`.
    pub fn brake(&self, s: &Scenario, b: Braked, t: f64, y: &[f64], sink: &mut Sink) -> DynamicBrake {
        let Braked { i, p, n0_n, v_col, rc, w } = b;
        let v = y[v_col];
        let mut dynb = DynamicBrake { extra_col: rc.map(|c| c.ym), ..DynamicBrake::default() };
        if p.kind != VehicleKind::Locomotive {
            return dynb;
        }
        let app = s.braking.application.factor(t);
        let r0 = p.wheel_radius_m;
        let cap = w.cap_n;
        let (avail, davail) = Self::available(s, v, r0);
        let (avail, davail) = (w.torque_factor * avail, w.torque_factor * davail);
        match (self.ctrl_of[i], rc, &self.mrac) {
            (Some(_), Some(c), Some(mp)) => {
                let (ym, ymd) = (y[c.ym], y[c.ymd]);
                // The reference model, driven by r = envelope × u_c(v).
                let (uc, duc) = mp.desired.at(v);
                let (a1, a0) = (mp.a1m(), mp.a0m());
                sink.apply(
                    &[(c.row, 1.0)],
                    a0 * (app * uc) - a1 * ymd - a0 * ym,
                    &[(v_col, a0 * app * duc), (c.ymd, -a1), (c.ym, -a0)],
                );
                // The axle's total creep force tracks y_m·μN (y_p sees both brakes): the
                // motor gives what the air brake leaves, within its limit. Read through
                // the table, y_p = y_m is reached at the true F_cr/(μN) `yt`.
                if !s.braking.dynamic_brake {
                    // No motor to give anything: the smooth minimum with a zero limit would
                    // dip below it, a small traction force (0.1 % of a 1 + 5 train's stop).
                    return dynb;
                }
                let (yt, dyt) = self.reading[i].as_ref().map_or((ym, 1.0), |r| r.true_at(ym));
                let eps = CORNER * cap;
                let n_scaled = w.load_factor * n0_n;
                let (want, dw_t, _) = smax(yt * cap - w.friction_n, 0.0, eps);
                let (f, d_want, d_motor) = smin(want, avail / r0, eps);
                dynb.force_n = f;
                dynb.d_extra = d_want * dw_t * cap * dyt;
                dynb.d_v = d_want * dw_t * (yt * n_scaled * w.mu.d_speed - w.d_friction) + d_motor * davail / r0;
                dynb.d_x = d_want * dw_t * yt * n_scaled * w.mu.d_position;
            }
            _ => match s.braking.control {
                Control::TorqueRamp { rate_nm_per_s } => {
                    dynb.force_n = rate_nm_per_s * (t - s.braking.application.delay_s).max(0.0) / r0;
                }
                _ => {
                    let cmd = app * s.braking.control.notch_fraction().unwrap_or(0.0);
                    dynb.force_n = cmd * avail / r0;
                    dynb.d_v = cmd * davail / r0;
                }
            },
        }
        dynb
    }

    /// Adds vehicle `b`'s controller (when it has one) and, for the front vehicle, the
    /// motor's current or excitation to the observation.
    pub fn observe(&self, s: &Scenario, b: Braked, t: f64, y: &[f64], dynb: &DynamicBrake, o: &mut Observation) {
        let Braked { i, p, rc, w, .. } = b;
        let (v, ym) = (y[b.v_col], rc.map(|c| y[c.ym]));
        let r0 = p.wheel_radius_m;
        let cap = w.cap_n;
        let demand = dynb.force_n + w.friction_n;
        let fnorm = if cap > 0.0 { (demand.abs() / cap).min(1.0) } else { 0.0 };
        let dyn_t = dynb.force_n * r0;
        if let (Some(_), Some(ym), Some(mp)) = (self.ctrl_of[i], ym, &self.mrac) {
            let (measured, ratio) = match &self.reading[i] {
                Some(r) => {
                    let (m, x) = r.read(fnorm);
                    (m, Some(x))
                }
                None => (fnorm, None),
            };
            let avail = Self::available(s, v, r0).0;
            o.controllers.push(ControllerObservation {
                plant_output: fnorm,
                measured_output: measured,
                n_over_s_t_per_m: ratio,
                reference_output: ym,
                reference_input: s.braking.application.factor(t) * mp.desired.at(v).0,
                command: if p.kind == VehicleKind::Locomotive { (dyn_t / avail.max(1e-9)).min(1.0) } else { 0.0 },
                saturated: ym * cap >= avail / r0,
                phi1: 1.0,
                phi2: 0.0,
            });
        }
        if i == 0 {
            let b = &s.braking;
            match b.motor {
                MotorKind::Dc => o.motor_current_a = Some(dyn_t / b.dc.axle_torque_per_amp()),
                MotorKind::Ac => o.excitation_frequency_hz = Some(b.ac.excitation_frequency_hz(dyn_t, v / r0)),
            }
        }
    }
}

/// The N/S_T reading of one locomotive's axles at their static load (the controller's plant
/// output here is the axles' demand over their static μN): the table's F_cr/(μN) at the axle's own torque/creep slope, as a function
/// of the true F_cr/(μN), and its inverse, tabulated at construction.
#[derive(Clone)]
struct Reading {
    curve: CalibrationCurve,
    /// N/S_T at τ = 0 (1/m); at τ it is this × f'(0)/f'(τ).
    ratio0: f64,
    /// (reading, true) pairs, both increasing, from (0, 0), read linearly.
    pairs: Table,
}

impl Reading {
    /// Points of the inverse: enough that its linear pieces are far finer than the table's rows.
    const POINTS: usize = 400;

    fn new(curve: &CalibrationCurve, ellipse: &Ellipse, axle_load_n: f64, r0: f64) -> Self {
        let nw = 0.5 * axle_load_n;
        let k = ellipse.creep_stiffness_n(nw);
        // N/S_T = N/(2·r0·k·f'(τ)) for the two wheels; f'(0) = 3π/4.
        let ratio0 = nw / (r0 * k * 0.75 * std::f64::consts::PI);
        let mut r = Self { curve: curve.clone(), ratio0, pairs: Table::linear(vec![(0.0, 0.0)]) };
        // Below the table's first row the reading holds that row's value: the last true value
        // that reads it joins the origin linearly.
        let first = curve.rows().next().map_or(0.0, |p| p.1);
        let mut last_flat = 0.0;
        for j in 1..Self::POINTS {
            let y = 0.999 * j as f64 / Self::POINTS as f64;
            let (m, _) = r.read(y);
            if m <= first {
                last_flat = y;
            } else {
                let pairs = &mut r.pairs.rows;
                if pairs.len() == 1 {
                    pairs.push((first, last_flat));
                }
                if m > pairs.last().map_or(0.0, |p| p.0) {
                    pairs.push((m, y));
                }
            }
        }
        r
    }

    /// The reading at a true F_cr/(μN) `y`, with the N/S_T it comes from.
    fn read(&self, y: f64) -> (f64, f64) {
        let tau = tau_for(y.clamp(0.0, 0.999_999));
        let (_, df) = normalized_creep(tau);
        let x = self.ratio0 * (0.75 * std::f64::consts::PI) / df.max(1e-9);
        (self.curve.at(x).0, x)
    }

    /// The true F_cr/(μN) that reads `m`, and its slope.
    fn true_at(&self, m: f64) -> (f64, f64) {
        let p = &self.pairs.rows;
        if m < p[0].0 {
            // The first piece extends below the origin: y_m may undershoot zero by round-off.
            let (a, b) = (p[0], p[1]);
            let s = (b.1 - a.1) / (b.0 - a.0);
            return (a.1 + s * (m - a.0), s);
        }
        self.pairs.eval(m)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::engine::contact::ContactGeometry;

    #[test]
    fn the_reading_inverts_and_rises() {
        let loco = VehicleParams::locomotive_sd90mac();
        let r = Reading::new(
            &CalibrationCurve::shipped(),
            &ContactGeometry::default().ellipse(),
            loco.static_axle_load_n(GRAVITY_MPS2),
            loco.wheel_radius_m,
        );
        // Round trip over the controller's working range: the true value found for a reading
        // reads back to it, to the linear pieces' error (400 points: below 1e-3).
        let mut last = 0.0;
        for k in 1..=19 {
            let m = 0.05 * k as f64;
            let (y, dy) = r.true_at(m);
            assert!(y > last && dy > 0.0, "reading {m}: true {y}, slope {dy}");
            assert!((r.read(y).0 - m).abs() < 1e-3, "reading {m}: true {y} reads {}", r.read(y).0);
            last = y;
        }
        // At the static load the table reads high (docs/study.md): the true value is lower.
        assert!(r.true_at(0.6).0 < 0.6);
        assert_eq!(r.true_at(0.0).0, 0.0);
    }
}
