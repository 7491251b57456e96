//! The study's figures: which runs and panels mirror which dissertation figure, and the
//! series each panel plots from the traced predictions.

use super::error::StudyError;
use super::plot::{self, Panel, Series};
use super::runner::Run;
use crate::engine::Prediction;
use std::path::{Path, PathBuf};

/// What a panel shows.
#[derive(Clone, Copy, Debug)]
pub enum Quantity {
    /// Front-of-train distance (m), ending at the computed stopping point.
    Distance,
    /// Mean train speed (km/h), ending at zero at the stopping time.
    Speed,
    /// Speed of each run minus the first run's (km/h), on the shared sample times.
    SpeedMinusFirst,
    /// Distance of each run minus the first run's (m), on the shared sample times.
    DistanceMinusFirst,
    /// Normalized creep force of the first locomotive's first axle (-).
    FirstAxleCreep,
    /// Largest normalized creep force over all axles (-).
    MaxCreep,
    /// Every coupler force of the (single) run (kN).
    Couplers,
    /// The first coupler's force of each run (kN), with its computed peak in the legend.
    FirstCoupler,
    /// MRAC: the first controlled axle's y_p = F_cr/(μN) against the reference output y_m,
    /// with μ under that axle (-).
    CreepTracking,
    /// DC motor current of the first axle (A).
    MotorCurrent,
    /// AC excitation frequency of the first axle (Hz).
    ExcitationFrequency,
    /// Braking torque on the first axle, dynamic plus air (kN·m).
    BrakingTorque,
}

impl Quantity {
    /// Normalized creep forces are bounded by 1 and sit near it; an axis to 1.35 keeps the
    /// top of the panel free for the legend.
    fn y_top(self) -> Option<f64> {
        match self {
            Quantity::FirstAxleCreep | Quantity::MaxCreep | Quantity::CreepTracking => Some(1.35),
            _ => None,
        }
    }

    fn axis(self) -> (&'static str, &'static str) {
        match self {
            Quantity::Distance => ("Distance travelled", "distance (m)"),
            Quantity::Speed => ("Train speed", "speed (km/h)"),
            Quantity::SpeedMinusFirst => ("Mean train speed difference", "speed difference (km/h)"),
            Quantity::DistanceMinusFirst => ("Distance difference", "distance difference (m)"),
            Quantity::FirstAxleCreep => ("Normalized creep force, first wheelset", "F_cr / (μN) (-)"),
            Quantity::MaxCreep => ("Largest normalized creep force, any axle", "max F_cr / (μN) (-)"),
            Quantity::Couplers => ("Coupler forces (buff < 0 < draft)", "coupler force (kN)"),
            Quantity::FirstCoupler => ("Coupler 1 force (buff < 0 < draft)", "coupler force (kN)"),
            Quantity::CreepTracking => ("Normalized creep y_p, reference y_m, adhesion μ", "y_p, y_m, μ (-)"),
            Quantity::MotorCurrent => ("DC motor current, first wheelset", "current (A)"),
            Quantity::ExcitationFrequency => ("AC excitation frequency, first wheelset", "frequency (Hz)"),
            Quantity::BrakingTorque => ("Braking torque, first wheelset (dynamic + air)", "torque (kN·m)"),
        }
    }
}

/// One figure: a file, a caption naming the dissertation figure it mirrors, the runs
/// (case, role, legend label) and the panels.
struct FigureSpec {
    file: &'static str,
    caption: &'static str,
    runs: &'static [(&'static str, &'static str, &'static str)],
    panels: &'static [Quantity],
}

const NOTCHES_MU04: [(&str, &str, &str); 3] = [
    ("ch4.5.5-mu0.4-all-notches", "requests[0]", "notch 1"),
    ("ch4.5.5-mu0.4-all-notches", "requests[1]", "notch 2"),
    ("ch4.5.5-mu0.4-all-notches", "requests[2]", "notch 3"),
];

/// Chapter-5 panels: (a) y_p against y_m with μ, (b) motor current or excitation frequency,
/// (c) braking torque, (d) coupler forces, (e) distance and speed.
const CH5_DC_PANELS: [Quantity; 6] = [
    Quantity::CreepTracking,
    Quantity::MotorCurrent,
    Quantity::BrakingTorque,
    Quantity::Couplers,
    Quantity::Distance,
    Quantity::Speed,
];
const CH5_AC_PANELS: [Quantity; 6] = [
    Quantity::CreepTracking,
    Quantity::ExcitationFrequency,
    Quantity::BrakingTorque,
    Quantity::Couplers,
    Quantity::Distance,
    Quantity::Speed,
];

const FIGURES: &[FigureSpec] = &[
    FigureSpec {
        file: "fig4_04_05_slack.svg",
        caption: "With and without coupler slack, 3 cars, 54 km/h, notch 2 (mirrors Figures 4.4 and 4.5)",
        runs: &[
            ("ch4.3-slack", "compare_with", "no slack (linear coupler)"),
            ("ch4.3-slack", "request", "slack 0.03 m"),
        ],
        panels: &[Quantity::Distance, Quantity::Speed, Quantity::SpeedMinusFirst, Quantity::FirstCoupler],
    },
    FigureSpec {
        file: "fig4_10_notch1_72kmh.svg",
        caption: "3 cars, 72 km/h, notch 1: the SIMPACK comparison case (mirrors Figure 4.10)",
        runs: &[("ch4.4-simpack", "request", "this model")],
        panels: &[Quantity::Distance, Quantity::Speed],
    },
    FigureSpec {
        file: "fig4_11_12_weight.svg",
        caption: "Loaded and empty wagons, 54 km/h, notch 2 (mirrors Figures 4.11 and 4.12)",
        runs: &[("ch4.5.1-loaded", "request", "loaded wagons"), ("ch4.5.1-empty", "request", "empty wagons")],
        panels: &[Quantity::Distance, Quantity::Speed],
    },
    FigureSpec {
        file: "fig4_13_14_18_notches.svg",
        caption: "Dynamic-brake notch 1, 2, 3 at μ = 0.4, 54 km/h (mirrors Figures 4.13, 4.14 and 4.18)",
        runs: &NOTCHES_MU04,
        panels: &[Quantity::Distance, Quantity::Speed, Quantity::FirstAxleCreep],
    },
    FigureSpec {
        file: "fig4_15_16_speeds.svg",
        caption: "Initial speed 54, 72, 90 km/h, notch 2 (mirrors Figures 4.15 and 4.16)",
        runs: &[
            ("ch4.5.3-speeds", "requests[0]", "54 km/h"),
            ("ch4.5.3-speeds", "requests[1]", "72 km/h"),
            ("ch4.5.3-speeds", "requests[2]", "90 km/h"),
        ],
        panels: &[Quantity::Distance, Quantity::Speed],
    },
    FigureSpec {
        file: "fig4_17_drag.svg",
        caption: "With and without aerodynamic drag, 90 km/h, notch 2 (mirrors Figure 4.17)",
        runs: &[("ch4.5.4-drag", "request", "with drag"), ("ch4.5.4-drag", "compare_with", "without drag")],
        panels: &[Quantity::Distance, Quantity::Speed, Quantity::DistanceMinusFirst],
    },
    FigureSpec {
        file: "fig4_18_19_adhesion.svg",
        caption: "Adhesion μ = 0.4 and 0.2, notches 2 and 3, 54 km/h (mirrors Figures 4.18 and 4.19)",
        runs: &[
            ("ch4.5.5-mu0.4-all-notches", "requests[1]", "μ 0.4, notch 2"),
            ("ch4.5.5-mu0.4-all-notches", "requests[2]", "μ 0.4, notch 3"),
            ("ch4.5.5-mu0.2-notch2", "request", "μ 0.2, notch 2"),
            ("ch4.5.5-mu0.2-notch3", "request", "μ 0.2, notch 3"),
        ],
        panels: &[Quantity::Distance, Quantity::Speed, Quantity::FirstAxleCreep, Quantity::MaxCreep],
    },
    FigureSpec {
        file: "fig4_20_cars.svg",
        caption: "3, 5 and 8 cars (1 locomotive + loaded wagons), 54 km/h, notch 2 (mirrors Figure 4.20)",
        runs: &[
            ("ch4.5.1-loaded", "request", "3 cars"),
            ("ch4.5.6-five-cars", "request", "5 cars"),
            ("ch4.5.6-eight-cars", "request", "8 cars"),
        ],
        panels: &[Quantity::Distance, Quantity::Speed],
    },
    FigureSpec {
        file: "fig5_4_1_dc_time_profile.svg",
        caption: "MRAC (per axle), DC motors, μ against time (Figure 5.14 stand-in), 4 cars, 90 km/h \
                  (mirrors the Section 5.4.1.1 figures, 5.15–5.29 range)",
        runs: &[("ch5.4.1-dc", "request", "DC, MRAC per axle")],
        panels: &CH5_DC_PANELS,
    },
    FigureSpec {
        file: "fig5_4_1_ac_time_profile.svg",
        caption: "MRAC (per axle), AC motors, μ against time (Figure 5.14 stand-in), 4 cars, 90 km/h \
                  (mirrors the Section 5.4.1.2 figures, 5.15–5.29 range)",
        runs: &[("ch5.4.1-ac", "request", "AC, MRAC per axle")],
        panels: &CH5_AC_PANELS,
    },
    FigureSpec {
        file: "fig5_4_2_dc_distance_profile.svg",
        caption: "MRAC (per axle), DC motors, μ against distance (Figure 5.30 stand-in), 4 cars, 90 km/h \
                  (mirrors the Section 5.4.2.1 figures, 5.31–5.40 range)",
        runs: &[("ch5.4.2-dc", "request", "DC, MRAC per axle")],
        panels: &CH5_DC_PANELS,
    },
    FigureSpec {
        file: "fig5_4_2_ac_distance_profile.svg",
        caption: "MRAC (per axle), AC motors, μ against distance (Figure 5.30 stand-in), 4 cars, 90 km/h \
                  (mirrors the Section 5.4.2.2 figures, 5.31–5.40 range)",
        runs: &[("ch5.4.2-ac", "request", "AC, MRAC per axle")],
        panels: &CH5_AC_PANELS,
    },
    FigureSpec {
        file: "fig_couplers_8cars.svg",
        caption: "Coupler forces, 8 cars, 54 km/h, notch 2 (no chapter-4 counterpart)",
        runs: &[("ch4.5.6-eight-cars", "request", "8 cars")],
        panels: &[Quantity::Couplers],
    },
];

/// The series of one panel from the runs of a figure.
fn panel_series(q: Quantity, runs: &[(&Prediction, &str)]) -> Vec<Series> {
    let tr = |p: &Prediction| p.trace.clone().unwrap_or_default();
    let mut out = Vec::new();
    match q {
        Quantity::Distance | Quantity::Speed => {
            for (p, label) in runs {
                let t = tr(p);
                let (mut x, mut y) =
                    (t.time_s, if matches!(q, Quantity::Distance) { t.distance_m } else { t.speed_kmh });
                // The trace stops at the last sample before standstill; end the curve at the
                // computed stopping point so the plot shows the reported distance and time.
                if let (Some(ts), Some(ds)) = (p.stopping_time_s, p.stopping_distance_m) {
                    x.push(ts);
                    y.push(if matches!(q, Quantity::Distance) { ds } else { 0.0 });
                }
                out.push(Series { label: label.to_string(), x, y });
            }
        }
        Quantity::SpeedMinusFirst | Quantity::DistanceMinusFirst => {
            let pick = |t: &crate::engine::prediction::Trace| {
                if matches!(q, Quantity::SpeedMinusFirst) {
                    t.speed_kmh.clone()
                } else {
                    t.distance_m.clone()
                }
            };
            if let Some((p0, label0)) = runs.first() {
                let t0 = tr(p0);
                let base = pick(&t0);
                for (p, label) in &runs[1..] {
                    let t = tr(p);
                    // Every trace is sampled from t = 0 at the same interval, so index i is the
                    // same time in both; compare only while both runs are still moving.
                    let y: Vec<f64> = pick(&t).iter().zip(&base).map(|(a, b)| a - b).collect();
                    let x = t.time_s[..y.len()].to_vec();
                    out.push(Series { label: format!("{label} − {label0}"), x, y });
                }
            }
        }
        Quantity::FirstAxleCreep | Quantity::MaxCreep => {
            for (p, label) in runs {
                let t = tr(p);
                let y = if matches!(q, Quantity::FirstAxleCreep) { t.normalized_creep } else { t.max_normalized_creep };
                out.push(Series { label: label.to_string(), x: t.time_s, y });
            }
        }
        Quantity::FirstCoupler => {
            for (p, label) in runs {
                let t = tr(p);
                let y = t.coupler_force_kn.iter().map(|row| row.first().copied().unwrap_or(f64::NAN)).collect();
                // A slack impact can be far shorter than the sampling interval; name the peak
                // the engine found so the plot does not hide it.
                let label = match p.coupler_envelope.first() {
                    Some(c) => format!("{label} (peak buff {:.0} kN at {:.2} s)", c.max_buff_kn, c.max_buff_time_s),
                    None => label.to_string(),
                };
                out.push(Series { label, x: t.time_s, y });
            }
        }
        Quantity::CreepTracking => {
            let several = runs.len() > 1;
            for (p, label) in runs {
                let t = tr(p);
                let name = |what: &str| if several { format!("{label}: {what}") } else { what.to_string() };
                out.push(Series { label: name("y_p (first wheelset)"), x: t.time_s.clone(), y: t.normalized_creep });
                if !t.reference_output.is_empty() {
                    out.push(Series {
                        label: name("y_m (reference model)"),
                        x: t.time_s.clone(),
                        y: t.reference_output,
                    });
                }
                out.push(Series { label: name("μ"), x: t.time_s, y: t.mu });
            }
        }
        Quantity::MotorCurrent | Quantity::ExcitationFrequency | Quantity::BrakingTorque => {
            for (p, label) in runs {
                let t = tr(p);
                let y = match q {
                    Quantity::MotorCurrent => t.motor_current_a,
                    Quantity::ExcitationFrequency => t.excitation_frequency_hz,
                    _ => t.braking_torque_nm.iter().map(|nm| nm / 1000.0).collect(),
                };
                let x = t.time_s[..y.len().min(t.time_s.len())].to_vec();
                out.push(Series { label: label.to_string(), x, y });
            }
        }
        Quantity::Couplers => {
            if let Some((p, _)) = runs.first() {
                let t = tr(p);
                let n = t.coupler_force_kn.first().map_or(0, Vec::len);
                for k in 0..n {
                    let y = t.coupler_force_kn.iter().map(|row| row.get(k).copied().unwrap_or(f64::NAN)).collect();
                    out.push(Series { label: format!("coupler {}", k + 1), x: t.time_s.clone(), y });
                }
            }
        }
    }
    out
}

/// Writes one figure of `panels` over the `selected` traced predictions (legend labels).
pub fn write_figure(
    path: &Path,
    caption: &str,
    selected: &[(&Prediction, &str)],
    panels: &[Quantity],
) -> Result<(), StudyError> {
    let panels: Vec<Panel> = panels
        .iter()
        .map(|&q| {
            let (title, y_label) = q.axis();
            Panel {
                title: title.to_string(),
                x_label: "time since brake request (s)".to_string(),
                y_label: y_label.to_string(),
                series: panel_series(q, selected),
                y_top: q.y_top(),
            }
        })
        .collect();
    plot::write_svg(path, caption, &panels)
}

/// Writes every figure whose runs are all there; returns the files written.
pub fn write_figures(runs: &[Run], out: &Path) -> Result<Vec<PathBuf>, StudyError> {
    let mut written = Vec::new();
    for fig in FIGURES {
        let mut selected = Vec::new();
        let mut missing = Vec::new();
        for (case, role, label) in fig.runs {
            match runs.iter().find(|r| r.case_id == *case && r.role == *role).map(|r| r.traced.as_ref()) {
                Some(Ok(p)) => selected.push((p, *label)),
                _ => missing.push(format!("{case} {role}")),
            }
        }
        if !missing.is_empty() {
            eprintln!("skipping {}: no prediction for {}", fig.file, missing.join(", "));
            continue;
        }
        let path = out.join(fig.file);
        write_figure(&path, fig.caption, &selected, fig.panels)?;
        written.push(path);
    }
    Ok(written)
}
