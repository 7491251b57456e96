//! `ptc-brake study calibrate`: the N/S_T calibration of chapter 5.3.2, by the dissertation's
//! own procedure. A locomotive at speed has its axle torque ramped at fixed μ until the wheel
//! slips; along the ramp, S_T = dτ/dξ (eq 5.3) is taken from the torque and creepage the
//! controller can measure, and the normalized creep force F_cr/(μN) is tabulated against the
//! normal-load-torque-creep ratio N/S_T (Figures 5.5–5.9). The dissertation finds the curve
//! independent of μ and nearly of the load; `spread` measures how far that holds here.

use super::error::StudyError;
use super::plot::{write_svg, Panel, Series};
use crate::engine::adhesion::Adhesion;
use crate::engine::brakes::Application;
use crate::engine::contact::FrictionLaw;
use crate::engine::model::full::FullModel;
use crate::engine::model::{Observation, TrainModel};
use crate::engine::predict::predict_on;
use crate::engine::scenario::{Control, OutputOptions, Scenario};
use crate::engine::solver::{Jacobian, System};
use crate::engine::vehicle::VehicleParams;
use crate::engine::Budget;
use std::fmt::Write as _;
use std::path::Path;

/// Adhesion coefficients of the procedure (Figures 5.5, 5.6, 5.8).
pub const MUS: [f64; 3] = [0.1, 0.2, 0.4];
/// Locomotive carbody masses of the procedure (kg): the SD90MAC's 190,500 and a lighter and a
/// heavier one (Figures 5.7, 5.9).
pub const CARBODY_MASSES_KG: [f64; 3] = [150_000.0, 190_500.0, 230_000.0];
/// Ramp duration to the slip torque μN·r0 (s): slow against the wheel's millisecond dynamics,
/// so the points are quasi-static.
const RAMP_TO_SLIP_S: f64 = 10.0;
/// Trace interval (s).
const SAMPLE_S: f64 = 0.02;

/// One point of a ramp test.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Point {
    /// Axle braking torque τ (N·m).
    pub torque_nm: f64,
    /// Creepage ξ (-).
    pub creepage: f64,
    /// Torque/creep slope S_T = dτ/dξ (N·m).
    pub s_t_nm: f64,
    /// Normal load of the axle N (N).
    pub load_n: f64,
    /// N/S_T (1/m).
    pub n_over_s_t: f64,
    /// F_cr/(μN) (-).
    pub normalized_creep: f64,
}

/// The ramp test for one μ and locomotive mass: the first axle's points up to the slip.
pub fn ramp_test(mu: f64, carbody_mass_kg: f64) -> Result<Vec<Point>, StudyError> {
    let loco = VehicleParams { carbody_mass_kg, ..VehicleParams::locomotive_sd90mac() };
    let slip_torque = mu * loco.static_axle_load_n(crate::engine::scenario::GRAVITY_MPS2) * loco.wheel_radius_m;
    let mut s = Scenario::seed_notch(vec![loco], 120.0, mu, 1);
    s.adhesion = Adhesion::Constant(mu);
    s.braking.control = Control::TorqueRamp { rate_nm_per_s: slip_torque / RAMP_TO_SLIP_S };
    s.braking.application = Application { delay_s: 0.5, ramp_s: 0.0 };
    s.braking.air_brake = None;
    s.model.max_time_s = 0.5 + 1.3 * RAMP_TO_SLIP_S;
    // Chapter 5.3.2's procedure on the contact it was written for (eq 2.12, no fall of μ with
    // slip): the table maps N/S_T to F_cr/(μN) in the adhesion region, where the wheel slips
    // at mm/s and falling friction leaves μ within a few per cent; past the peak, where the
    // two contacts part, the ramp has ended (f ≥ 0.995).
    s.model.friction = FrictionLaw::Constant;
    s.output = OutputOptions { trace_interval_s: Some(SAMPLE_S), distance_only: false };
    let model = Landed::new(FullModel::new(&s), s.model.max_time_s);
    let p = predict_on(&model, &s, &Budget::unlimited())?;
    let tr = p.trace.ok_or_else(|| StudyError::Check("the ramp run returned no trace".into()))?;
    let mut points = Vec::new();
    for i in 1..tr.time_s.len().saturating_sub(1) {
        let f = tr.normalized_creep[i];
        if f >= 0.995 {
            break; // the wheel slips
        }
        let (dtau, dxi) =
            (tr.braking_torque_nm[i + 1] - tr.braking_torque_nm[i - 1], tr.creepage[i + 1] - tr.creepage[i - 1]);
        if tr.braking_torque_nm[i - 1] <= 0.0 || dxi <= 0.0 {
            continue; // before the ramp, or no creep change to take a slope from
        }
        let s_t = dtau / dxi;
        let load = tr.normal_load_kn[i] * 1000.0;
        points.push(Point {
            torque_nm: tr.braking_torque_nm[i],
            creepage: tr.creepage[i],
            s_t_nm: s_t,
            load_n: load,
            n_over_s_t: load / s_t,
            normalized_creep: f,
        });
    }
    Ok(points)
}

/// The ramp's model with its steps landing on the sample times. S_T is a central difference of
/// torque and creepage between samples, which amplifies the integration error in them: steps
/// no longer than the sampling interval keep the table within 1.4e-3 of a run at rtol 1e-8,
/// where free steps at the default rtol are 1.8e-2 off. (A request's trace never steers the
/// steps; this procedure asks for it on its own model.)
struct Landed {
    model: FullModel,
    samples: Vec<f64>,
}

impl Landed {
    fn new(model: FullModel, max_time_s: f64) -> Self {
        let samples = (1..).map(|k| k as f64 * SAMPLE_S).take_while(|&t| t < max_time_s).collect();
        Self { model, samples }
    }
}

impl System for Landed {
    fn n_pos(&self) -> usize {
        self.model.n_pos()
    }
    fn n(&self) -> usize {
        self.model.n()
    }
    fn rate_index(&self) -> &[usize] {
        self.model.rate_index()
    }
    fn eval(&self, t: f64, y: &[f64], dudt: &mut [f64], jac: Option<&mut Jacobian>) {
        self.model.eval(t, y, dudt, jac)
    }
    fn elimination_order(&self) -> Vec<usize> {
        self.model.elimination_order()
    }
    fn atol(&self) -> Vec<f64> {
        self.model.atol()
    }
    fn time_breakpoints(&self) -> Vec<f64> {
        self.model.time_breakpoints().into_iter().chain(self.samples.iter().copied()).collect()
    }
    fn depends_on_time(&self, t0: f64, t1: f64) -> bool {
        self.model.depends_on_time(t0, t1)
    }
    fn next_state_event(&self, t: f64, y: &[f64], dydt: &[f64], h: f64) -> Option<f64> {
        self.model.next_state_event(t, y, dydt, h)
    }
    fn snap_to_event(&self, y: &mut [f64]) {
        self.model.snap_to_event(y)
    }
}

impl TrainModel for Landed {
    fn initial_state(&self) -> Vec<f64> {
        self.model.initial_state()
    }
    fn observe_into(&self, t: f64, y: &[f64], dydt: &[f64], o: &mut Observation) {
        self.model.observe_into(t, y, dydt, o)
    }
    fn momentum_weights(&self) -> &[(usize, f64)] {
        self.model.momentum_weights()
    }
    fn front_position_index(&self) -> usize {
        self.model.front_position_index()
    }
    fn holding_n(&self, t: f64, y: &[f64]) -> (f64, f64) {
        self.model.holding_n(t, y)
    }
    fn axle_counts(&self) -> Vec<usize> {
        self.model.axle_counts()
    }

    fn measurement(&self) -> Option<crate::engine::control::MeasurementKind> {
        self.model.measurement()
    }
}

/// F_cr/(μN) at a given N/S_T by linear interpolation along a ramp (None outside its range).
pub fn at(points: &[Point], n_over_s_t: f64) -> Option<f64> {
    points.windows(2).find_map(|w| {
        let (a, b) = (w[0], w[1]);
        let (lo, hi) = (a.n_over_s_t.min(b.n_over_s_t), a.n_over_s_t.max(b.n_over_s_t));
        (n_over_s_t >= lo && n_over_s_t <= hi && hi > lo).then(|| {
            a.normalized_creep
                + (b.normalized_creep - a.normalized_creep) * (n_over_s_t - a.n_over_s_t)
                    / (b.n_over_s_t - a.n_over_s_t)
        })
    })
}

/// Rows of the engine's table: F_cr/(μN) from 0.05 to 0.95 in steps of 0.05, then 0.97, 0.98
/// and 0.99. Rows are spaced in F_cr/(μN), not in N/S_T, because the curve rises steeply from
/// the linear creep region.
pub const TABLE_LEVELS: [f64; 22] = [
    0.05, 0.10, 0.15, 0.20, 0.25, 0.30, 0.35, 0.40, 0.45, 0.50, 0.55, 0.60, 0.65, 0.70, 0.75, 0.80, 0.85, 0.90, 0.95,
    0.97, 0.98, 0.99,
];

/// N/S_T where a ramp first reaches F_cr/(μN) = `level`, by linear interpolation.
pub fn ratio_at_level(points: &[Point], level: f64) -> Option<f64> {
    points.windows(2).find_map(|w| {
        let (a, b) = (w[0], w[1]);
        (a.normalized_creep <= level && b.normalized_creep >= level && b.normalized_creep > a.normalized_creep).then(
            || {
                a.n_over_s_t
                    + (b.n_over_s_t - a.n_over_s_t) * (level - a.normalized_creep)
                        / (b.normalized_creep - a.normalized_creep)
            },
        )
    })
}

/// The engine's table (`src/engine/control/calibration_table.csv`): at each of
/// [`TABLE_LEVELS`], the mean over the curves of the N/S_T where they reach it.
pub fn table_csv(curves: &[&[Point]]) -> String {
    let mut table = String::from("n_over_s_t_per_m,normalized_creep\n");
    for level in TABLE_LEVELS {
        let x: Vec<f64> = curves.iter().filter_map(|c| ratio_at_level(c, level)).collect();
        if x.len() == curves.len() {
            let _ = writeln!(table, "{:.6e},{level:.2}", x.iter().sum::<f64>() / x.len() as f64);
        }
    }
    table
}

/// The engine's table regenerated by the procedure: the three μ ramps on the 190.5 t
/// locomotive.
pub fn engine_table() -> Result<String, StudyError> {
    let ramps = MUS.iter().map(|&mu| ramp_test(mu, 190_500.0)).collect::<Result<Vec<_>, _>>()?;
    let curves: Vec<&[Point]> = ramps.iter().map(|p| p.as_slice()).collect();
    Ok(table_csv(&curves))
}

/// The range of N/S_T every curve covers (lo, hi).
fn shared_range(curves: &[&[Point]]) -> (f64, f64) {
    let lo = curves
        .iter()
        .map(|c| c.iter().map(|p| p.n_over_s_t).fold(f64::INFINITY, f64::min))
        .fold(f64::NEG_INFINITY, f64::max);
    let hi = curves
        .iter()
        .map(|c| c.iter().map(|p| p.n_over_s_t).fold(f64::NEG_INFINITY, f64::max))
        .fold(f64::INFINITY, f64::min);
    (lo, hi)
}

/// The largest difference in F_cr/(μN) between curves at a common N/S_T, over the range they
/// share (sampled at 200 points).
pub fn spread(curves: &[&[Point]]) -> f64 {
    let (lo, hi) = shared_range(curves);
    if hi.partial_cmp(&lo) != Some(std::cmp::Ordering::Greater) {
        return f64::NAN;
    }
    (0..=200)
        .map(|k| lo + (hi - lo) * k as f64 / 200.0)
        .filter_map(|x| {
            let v: Vec<f64> = curves.iter().filter_map(|c| at(c, x)).collect();
            (v.len() == curves.len()).then(|| {
                v.iter().cloned().fold(f64::NEG_INFINITY, f64::max) - v.iter().cloned().fold(f64::INFINITY, f64::min)
            })
        })
        .fold(0.0, f64::max)
}

/// Runs every ramp, prints the spreads, writes the table (CSV) and Figures 5.5–5.9 (SVG).
pub fn run(out: &Path) -> Result<(), StudyError> {
    std::fs::create_dir_all(out).map_err(StudyError::io("creating", out))?;
    let mut by_mu = Vec::new();
    for &mu in &MUS {
        by_mu.push((mu, ramp_test(mu, 190_500.0)?));
    }
    let mut by_mass = Vec::new();
    for &m in &CARBODY_MASSES_KG {
        by_mass.push((m, ramp_test(0.2, m)?));
    }
    let mut csv =
        String::from("mu,carbody_mass_kg,torque_nm,creepage,s_t_nm,load_n,n_over_s_t_per_m,normalized_creep\n");
    for (mu, m, pts) in by_mu.iter().map(|(mu, p)| (*mu, 190_500.0, p)).chain(by_mass.iter().map(|(m, p)| (0.2, *m, p)))
    {
        for p in pts {
            let _ = writeln!(
                csv,
                "{mu},{m},{:.3},{:.6e},{:.6e},{:.1},{:.6e},{:.6}",
                p.torque_nm, p.creepage, p.s_t_nm, p.load_n, p.n_over_s_t, p.normalized_creep
            );
        }
    }
    let points_csv = out.join("calibration_points.csv");
    std::fs::write(&points_csv, csv).map_err(StudyError::io("writing", &points_csv))?;
    let curves: Vec<&[Point]> = by_mu.iter().map(|(_, p)| p.as_slice()).collect();
    let table = out.join("calibration_table.csv");
    std::fs::write(&table, table_csv(&curves)).map_err(StudyError::io("writing", &table))?;
    let s_mu = spread(&curves);
    let mass_curves: Vec<&[Point]> = by_mass.iter().map(|(_, p)| p.as_slice()).collect();
    let s_mass = spread(&mass_curves);
    println!("N/S_T calibration (first axle, ramp to slip in {RAMP_TO_SLIP_S} s):");
    println!("  spread of F_cr/(μN) at equal N/S_T over μ = 0.1, 0.2, 0.4 (190.5 t): {s_mu:.4}");
    println!("  spread over carbody masses 150, 190.5, 230 t (μ = 0.2): {s_mass:.4}");
    let series =
        |set: &[(f64, Vec<Point>)], label: &dyn Fn(f64) -> String, x: fn(&Point) -> f64, y: fn(&Point) -> f64| {
            set.iter()
                .map(|(k, p)| Series { label: label(*k), x: p.iter().map(x).collect(), y: p.iter().map(y).collect() })
                .collect::<Vec<_>>()
        };
    let mu_label = |m: f64| format!("μ = {m}");
    let mass_label = |m: f64| format!("{:.1} t carbody", m / 1000.0);
    write_svg(
        &out.join("fig5_05_06_08_calibration_mu.svg"),
        "N/S_T calibration against μ (Figures 5.5, 5.6, 5.8 of the dissertation)",
        &[
            Panel {
                title: "Braking torque against creepage (Fig. 5.5)".into(),
                x_label: "creepage ξ (-)".into(),
                y_label: "axle torque τ (kN·m)".into(),
                series: series(&by_mu, &mu_label, |p| p.creepage, |p| p.torque_nm / 1000.0),
                y_top: None,
            },
            Panel {
                title: "F_cr/(μN) against S_T = dτ/dξ (Fig. 5.6)".into(),
                x_label: "S_T (MN·m)".into(),
                y_label: "F_cr/(μN) (-)".into(),
                series: series(&by_mu, &mu_label, |p| p.s_t_nm / 1e6, |p| p.normalized_creep),
                y_top: Some(1.35),
            },
            Panel {
                title: format!("F_cr/(μN) against N/S_T (Fig. 5.8), spread {s_mu:.3}"),
                x_label: "N/S_T (1/m)".into(),
                y_label: "F_cr/(μN) (-)".into(),
                series: series(&by_mu, &mu_label, |p| p.n_over_s_t, |p| p.normalized_creep),
                y_top: Some(1.35),
            },
        ],
    )?;
    write_svg(
        &out.join("fig5_07_09_calibration_load.svg"),
        "N/S_T calibration against locomotive mass, μ = 0.2 (Figures 5.7, 5.9 of the dissertation)",
        &[
            Panel {
                title: "F_cr/(μN) against S_T (Fig. 5.7)".into(),
                x_label: "S_T (MN·m)".into(),
                y_label: "F_cr/(μN) (-)".into(),
                series: series(&by_mass, &mass_label, |p| p.s_t_nm / 1e6, |p| p.normalized_creep),
                y_top: Some(1.35),
            },
            Panel {
                title: format!("F_cr/(μN) against N/S_T (Fig. 5.9), spread {s_mass:.3}"),
                x_label: "N/S_T (1/m)".into(),
                y_label: "F_cr/(μN) (-)".into(),
                series: series(&by_mass, &mass_label, |p| p.n_over_s_t, |p| p.normalized_creep),
                y_top: Some(1.35),
            },
        ],
    )?;
    println!("  wrote calibration_points.csv, calibration_table.csv and two figures to {}", out.display());
    println!("  (the engine reads src/engine/control/calibration_table.csv: copy the new table there)");
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn interpolation_and_spread() {
        let mk = |x: f64, f: f64| Point {
            torque_nm: 0.0,
            creepage: 0.0,
            s_t_nm: 1.0,
            load_n: x,
            n_over_s_t: x,
            normalized_creep: f,
        };
        let a = vec![mk(0.0, 0.0), mk(1.0, 1.0)];
        let b = vec![mk(0.0, 0.1), mk(1.0, 1.1)];
        assert_eq!(at(&a, 0.5), Some(0.5));
        assert!((spread(&[&a, &b]) - 0.1).abs() < 1e-12);
    }
}
