//! The analytic Jacobian against finite differences, the elimination order, static equilibrium.

use super::super::TrainModel;
use super::*;
use crate::engine::adhesion::{Adhesion, Interpolation, Table};
use crate::engine::brakes::MotorKind;
use crate::engine::control::estimator::SlopeEstimator;
use crate::engine::coupler::CouplerLaw;
use crate::engine::scenario::Control;
use crate::engine::solver::{Jacobian, System};
use crate::engine::track::Curve;
use crate::engine::track::Track;

/// A scenario that switches on every term: slack couplers, grade and curve, μ linear in
/// distance, DC in its fade region, air brake on its ramp, energy audit.
fn busy_scenario() -> Scenario {
    let mut v = vec![VehicleParams::locomotive_sd90mac(), VehicleParams::wagon_loaded(), VehicleParams::wagon_empty()];
    v[2].carbody_mass_kg = 40_000.0;
    let mut s = Scenario::seed_notch(v, 10.0, 0.2, 2);
    s.adhesion =
        Adhesion::ByDistance(Table { rows: vec![(-200.0, 0.15), (200.0, 0.3)], interpolation: Interpolation::Linear });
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
                _ if j == XC || j == xb(0) || j == xb(1) => (0.05, 0.05),
                _ if j >= xw(0) => (0.05, 0.05),
                _ => (1e-4, 1e-3),
            };
            y[c.p_off + j] += dp * rnd();
            y[np + c.u_off + j] += dv * rnd();
        }
        if c.lumped.is_some() {
            continue;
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
            use crate::engine::control::mrac::var::{rate, PHI1, PHI2, Q1, Q1_D, Q2, Q2_D, RATES, YM, YM_D};
            let u = m.n_pos + k.u_off;
            y[k.p_off + YM] = 0.4 + 0.01 * i as f64;
            y[k.p_off + Q1] = 0.02;
            y[k.p_off + Q2] = 0.015;
            y[u + rate(YM_D)] = 0.1;
            y[u + rate(Q1_D)] = -0.05;
            y[u + rate(Q2_D)] = 0.03;
            y[u + rate(PHI1)] = 0.9;
            y[u + rate(PHI2)] = 0.1;
            if m.estimates_slope() {
                // An estimator while excited: filters lagging their inputs, σ mid-range.
                use estimator::var::*;
                let e = u + RATES;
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

/// The busy scenario at hybrid fidelity with the automatic air brake applying: the wagons
/// lumped, their shoes pressing, the locomotive multibody.
fn busy_hybrid() -> Scenario {
    use crate::engine::brakes::pneumatic::{ApplicationKind, Pneumatic};
    let mut s = busy_scenario();
    s.model.fidelity = crate::engine::scenario::Fidelity::Hybrid;
    s.braking.pneumatic = Some(Pneumatic::new(ApplicationKind::FullService));
    s
}

#[test]
fn hybrid_lumps_the_wagons_and_keeps_the_locomotive() {
    let s = busy_hybrid();
    let m = FullModel::new(&s);
    let lumped: Vec<bool> = m.cars.iter().map(|c| c.lumped.is_some()).collect();
    assert_eq!(lumped, [false, true, true]);
    // 15 + 2·6 states of the six-axle locomotive, 2 for each wagon, the energy audit's 4.
    assert_eq!(m.n, (9 + 6) + (9 + 12) + 2 * 2 + AUDIT);
    let mut o = m.elimination_order();
    o.sort_unstable();
    assert_eq!(o, (0..m.n - m.n_pos).collect::<Vec<_>>());
}

#[test]
fn hybrid_analytic_jacobian_matches_finite_differences() {
    // Notch, and MRAC on AC motors; at 10 s the air brake's cylinders are filling.
    for mrac in [false, true] {
        let mut s = busy_hybrid();
        if mrac {
            s.braking.control = Control::Mrac(MracParams::default());
            s.braking.motor = MotorKind::Ac;
        }
        let m = FullModel::new(&s);
        let mut y = perturbed_state(&m);
        for (i, k) in m.ctrls.iter().enumerate() {
            use crate::engine::control::mrac::var::{rate, PHI1, PHI2, YM};
            y[k.p_off + YM] = 0.4 + 0.01 * i as f64;
            y[m.n_pos + k.u_off + rate(PHI1)] = 0.9;
            y[m.n_pos + k.u_off + rate(PHI2)] = 0.1;
        }
        assert!(m.env.shoe_normal_n(1, 10.0) > 0.0, "the wagons' shoes press at 10 s");
        check_jacobian(&m, &y, 10.0);
    }
}

#[test]
fn hybrid_analytic_jacobian_matches_finite_differences_with_some_axles_sliding() {
    // The lightest axles of a lumped wagon slide first: find a μ at which a wagon's rear axles
    // slide and its front ones roll, each at least 0.5 % from its limit so that the finite
    // differences do not cross it, and check the weight transfer's entries there.
    use super::super::Observation;
    let mut found = false;
    for k in 0..300 {
        let mut s = busy_hybrid();
        s.adhesion = Adhesion::Constant(0.02 + 0.001 * k as f64);
        let m = FullModel::new(&s);
        let y = perturbed_state(&m);
        let mut o = Observation::for_consist(&m.axle_counts());
        // The observation's mean acceleration (from dydt) is not what this looks at.
        m.observe_into(10.0, &y, &vec![0.0; m.n], &mut o);
        let mixed = m.cars.iter().enumerate().filter(|(_, c)| c.lumped.is_some()).any(|(i, _)| {
            let (nc, load) = (&o.normalized_creep[i], &o.axle_load_n[i]);
            // A rolling axle's normalized creep is demand/(μN): the demand per μ is its product.
            let Some(r) = (0..nc.len()).find(|&q| nc[q] < 1.0) else { return false };
            let demand = nc[r] * load[r];
            let margins_ok = (0..nc.len()).all(|q| {
                let ratio = demand / load[q];
                (ratio - 1.0).abs() > 5e-3
            });
            nc.iter().any(|&f| f >= 1.0) && margins_ok
        });
        if mixed {
            check_jacobian(&m, &y, 10.0);
            found = true;
            break;
        }
    }
    assert!(found, "no μ found with a wagon partly sliding");
}

#[test]
fn analytic_jacobian_matches_finite_differences_on_falling_friction() {
    // Wheels slipping at a tenth and at nine tenths of their axle's speed: saturated, on the
    // falling branch of μ(w), where μ depends on V and ω through the slip velocity.
    let s = busy_scenario();
    assert!(!s.model.friction.is_constant(), "falling friction is the default");
    let m = FullModel::new(&s);
    let mut y = perturbed_state(&m);
    let np = m.n_pos;
    for c in m.cars.iter().filter(|c| c.lumped.is_none()) {
        for q in 0..c.nws {
            let v = y[np + c.u_off + xw(q)];
            let share = if q % 2 == 0 { 0.9 } else { 0.1 };
            y[np + c.u_off + c.om(q)] = v * share / c.p.wheel_radius_m;
        }
    }
    check_jacobian(&m, &y, 3.0);
}

#[test]
fn hybrid_analytic_jacobian_matches_finite_differences_with_axles_locked() {
    // A wagon's axles latched locked by an accepted step: they brake at a locked wheel's μ(V),
    // which falls with V.
    use super::super::Observation;
    let all_slide = |mu: f64| {
        let mut s = busy_hybrid();
        s.adhesion = Adhesion::Constant(mu);
        let m = FullModel::new(&s);
        let y = perturbed_state(&m);
        let mut o = Observation::for_consist(&m.axle_counts());
        m.observe_into(10.0, &y, &vec![0.0; m.n], &mut o);
        let slides = (0..m.cars.len())
            .filter(|&i| m.cars[i].lumped.is_some())
            .any(|i| o.normalized_creep[i].iter().all(|&f| f >= 1.0));
        slides.then_some((m, y, o))
    };
    let (m, y, o) = (1..60).find_map(|k| all_slide(0.06 - 0.001 * k as f64)).expect("a μ where a wagon slides");
    assert!(m.accept_step(&o), "the sliding axles lock");
    check_jacobian(&m, &y, 10.0);
}
