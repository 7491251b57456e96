//! The state vector of the chapter-3 model: vehicles front first, each `[positions | rates]`
//! block placed by [`Car::p_off`] and [`Car::u_off`], then the controllers, then the energy
//! audit; and every constant a run needs fixed once.

use super::super::environment::Environment;
use super::super::lumped::Lumped;
use super::{xb, xw, Car, Ctrl, FullModel, Law, AUDIT, XC};
use crate::engine::control::calibration::CalibrationCurve;
use crate::engine::control::{Arrangement, MracParams, PidParams};
use crate::engine::scenario::{Control, Fidelity, Scenario, GRAVITY_MPS2};
use crate::engine::vehicle::VehicleKind;

impl FullModel {
    /// Lays out the state vector and fixes every constant.
    pub fn new(s: &Scenario) -> Self {
        let centres = s.vehicle_centres_m();
        let mut cars = Vec::with_capacity(s.vehicles.len());
        let (mut p_off, mut u_off) = (0, 0);
        for (i, (v, &x0)) in s.vehicles.iter().zip(&centres).enumerate() {
            let nws = v.axles();
            let car = Car {
                p: v.clone(),
                nws,
                p_off,
                u_off,
                x0_m: x0,
                n0_n: v.static_axle_load_n(GRAVITY_MPS2),
                w_ws_t: Environment::wheelset_mass_t(v),
                drag: Environment::drag_ns2_per_m2(s, v),
                ctrl: vec![None; nws],
                lumped: (s.fidelity() == Fidelity::Hybrid && v.kind != VehicleKind::Locomotive)
                    .then(|| Lumped::of(s, i, v, x0)),
            };
            p_off += car.np();
            u_off += car.nu();
            cars.push(car);
        }
        let mut ctrls = Vec::new();
        let law = match &s.braking.control {
            Control::Mrac(m) => Some(Law::Mrac(m.clone())),
            Control::Pid(p) => Some(Law::Pid(p.clone())),
            Control::Notch { .. } | Control::TorqueRamp { .. } => None,
        };
        if let Some(m) = law.as_ref().filter(|_| s.braking.controls_motors()) {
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
            if c.lumped.is_some() {
                momentum.push((base + XC, c.p.total_mass_kg() / total));
                continue;
            }
            momentum.push((base + XC, c.p.carbody_mass_kg / total));
            for b in 0..2 {
                momentum.push((base + xb(b), c.p.bogie_mass_kg / total));
            }
            for q in 0..c.nws {
                momentum.push((base + xw(q), c.p.wheelset_mass_kg / total));
            }
        }
        let mut env = Environment::new(s);
        // The lumped wagons' air-brake onsets are stepped over, as the rigid group's are: each
        // is a kink in one wagon's brake force among a hundred, which the error control handles,
        // and landing on every one was 39 % of a 100-car hybrid stop's steps. The multibody
        // vehicles' onsets are landed on.
        let multibody = cars.iter().enumerate().filter(|(_, c)| c.lumped.is_none());
        let onsets = multibody.filter_map(|(i, _)| env.air.get(i)).map(|a| a.onset_s).filter(|t| t.is_finite());
        env.breakpoints = Environment::breakpoints(s, onsets.collect());
        Self {
            cars,
            ctrls,
            law,
            n_pos,
            n: n_pos + n_u,
            rate,
            audit_off,
            curve: match &s.braking.control {
                Control::Mrac(MracParams { measurement, .. }) | Control::Pid(PidParams { measurement, .. })
                    if measurement.uses_curve() =>
                {
                    Some(CalibrationCurve::shipped())
                }
                _ => None,
            },
            env,
            scenario: s.clone(),
            momentum,
            step_end: Default::default(),
            observed: Default::default(),
        }
    }
}
