//! `ptc-brake study slide`: what a sliding wheel costs. Two air-braked trains from 80 km/h,
//! dynamic brake off, stopped at the default fidelity over a sweep of the peak μ, each with
//! three contact laws: the dissertation's saturating curve (μ does not fall with
//! slip), Polach's falling friction with the default parameters (dry rail's fall, A 0.40,
//! B 0.60 s/m) and with his wet-rail rate (B 0.20 s/m).
//!
//! * `empties`: 3 ES44AC + 100 empty covered hoppers in full service, the train of issue 24,
//!   with the cars' brake as it was stated there (model m5's stand-in for an empty car, net
//!   braking ratio 0.25, no rigging loss): under the m6 defaults empties do not slide on
//!   these rails. μ 0.06–0.22.
//! * `mixed`: 3 ES44AC + 50 loaded and 50 empty covered hoppers in alternating blocks of ten,
//!   every car on the m6 defaults, in emergency, on wet rail (μ 0.03–0.11: below what the m6
//!   brakes need, nothing slides), so what slides first are the empties whose
//!   single-capacity brake is strong for their weight.
//!
//! Written: a summary (CSV and Markdown), distance against μ for both trains, and which
//! vehicles slid in each train at each μ.

use super::error::StudyError;
use super::plot::{write_svg, Panel, Series};
use super::report::write_file;
use super::runner::{run_request, Mode};
use serde_json::{json, Value};
use std::fmt::Write as _;
use std::path::Path;

/// Initial speed (km/h).
pub const SPEED_KMH: f64 = 80.0;
/// The peak μ swept for the empties (-): from rail that barely holds a wheel to damp, clean
/// rail.
pub const MUS_EMPTIES: [f64; 9] = [0.06, 0.08, 0.10, 0.12, 0.14, 0.16, 0.18, 0.20, 0.22];
/// The peak μ swept for the mixed train (-): wet and contaminated rail.
pub const MUS_MIXED: [f64; 9] = [0.03, 0.04, 0.05, 0.06, 0.07, 0.08, 0.09, 0.10, 0.11];

/// A train of the study.
pub struct StudyTrain {
    /// Its name in the tables and figures.
    pub name: &'static str,
    /// The request's `consist`.
    pub consist: Value,
    /// The air brake's application (`braking.pneumatic.application`).
    pub application: &'static str,
    /// The peak μ swept (-).
    pub mus: [f64; 9],
}

/// A contact law of the sweep: its legend and the request's `model.contact`.
pub fn laws() -> Vec<(&'static str, Value)> {
    vec![
        ("saturating (eq 2.12)", json!({"friction": "constant"})),
        ("falling, dry B 0.60 s/m (default)", json!({})),
        ("falling, wet B 0.20 s/m", json!({"decay_s_per_m": 0.2})),
    ]
}

/// The trains of the study.
pub fn trains() -> Vec<StudyTrain> {
    let empty_m5 = json!({"net_braking_ratio": 0.25, "rigging_efficiency": 1.0});
    let mut mixed = vec![json!({"preset": "locomotive_es44ac", "count": 3})];
    for block in 0..10 {
        let load = if block % 2 == 0 { "loaded" } else { "empty" };
        mixed.push(json!({"preset": format!("covered_hopper_{load}"), "count": 10}));
    }
    vec![
        StudyTrain {
            name: "empties",
            consist: json!([
                {"preset": "locomotive_es44ac", "count": 3},
                {"preset": "covered_hopper_empty", "count": 100, "brake": empty_m5}
            ]),
            application: "full_service",
            mus: MUS_EMPTIES,
        },
        StudyTrain { name: "mixed", consist: Value::Array(mixed), application: "emergency", mus: MUS_MIXED },
    ]
}

/// The request of one train at peak μ `mu` under contact law `contact`.
pub fn request(train: &StudyTrain, mu: f64, contact: &Value) -> Value {
    json!({
        "consist": train.consist,
        "initial_speed_kmh": SPEED_KMH,
        "adhesion": {"constant": mu},
        "braking": {"dynamic_brake": false, "pneumatic": {"application": train.application}},
        "model": {"contact": contact},
    })
}

/// One run: train, law, μ, and what it gave.
pub struct Point {
    /// Train name.
    pub train: &'static str,
    /// Law legend.
    pub law: &'static str,
    /// Peak μ (-).
    pub mu: f64,
    /// Stopping distance (m), `None` when it did not stop.
    pub distance_m: Option<f64>,
    /// Vehicles that slid, front = 0.
    pub lockup_vehicles: Vec<usize>,
}

/// Runs the sweep.
pub fn run_all() -> Result<Vec<Point>, StudyError> {
    let mut points = Vec::new();
    for train in trains() {
        for (law, contact) in laws() {
            for mu in train.mus {
                let p = run_request(&request(&train, mu, &contact), Mode::AsGiven)
                    .map_err(|e| e.within(format!("{}, {law}, μ {mu}", train.name)))?;
                points.push(Point {
                    train: train.name,
                    law,
                    mu,
                    distance_m: p.stopping_distance_m,
                    lockup_vehicles: p.lockup_vehicles,
                });
            }
        }
    }
    Ok(points)
}

/// The summary as CSV.
pub fn summary_csv(points: &[Point]) -> String {
    let mut s = String::from("train,law,mu,stopping_distance_m,vehicles_slid\n");
    for p in points {
        let d = p.distance_m.map_or(String::new(), |d| format!("{d:.1}"));
        let _ = writeln!(s, "{},{},{},{d},{}", p.train, p.law, p.mu, p.lockup_vehicles.len());
    }
    s
}

/// The summary as a Markdown table, one row per train and μ (docs/study.md quotes it).
pub fn summary_markdown(points: &[Point]) -> String {
    let laws = laws();
    let mut s = String::from("| train | μ |");
    for (law, _) in &laws {
        let _ = write!(s, " {law}: stop (m), vehicles slid |");
    }
    s.push_str("\n|---|---:|");
    s.push_str(&"---:|".repeat(laws.len()));
    s.push('\n');
    for StudyTrain { name: train, mus, .. } in trains() {
        for mu in mus {
            let _ = write!(s, "| {train} | {mu:.2} |");
            for (law, _) in &laws {
                let cell = points.iter().find(|p| p.train == train && p.law == *law && p.mu == mu).map_or(
                    "–".to_string(),
                    |p| {
                        let d = p.distance_m.map_or("did not stop".into(), |d| format!("{d:.0}"));
                        format!("{d}, {}", p.lockup_vehicles.len())
                    },
                );
                let _ = write!(s, " {cell} |");
            }
            s.push('\n');
        }
    }
    s
}

/// Distance against μ, one series per law, for one train.
fn distance_panel(points: &[Point], study_train: &StudyTrain) -> Panel {
    let train = study_train.name;
    let series = laws()
        .iter()
        .map(|(law, _)| {
            let mine: Vec<&Point> =
                points.iter().filter(|p| p.train == train && p.law == *law && p.distance_m.is_some()).collect();
            Series {
                label: law.to_string(),
                x: mine.iter().map(|p| p.mu).collect(),
                y: mine.iter().filter_map(|p| p.distance_m).collect(),
            }
        })
        .collect();
    Panel {
        title: format!("{train}: stopping distance, {}", study_train.application.replace('_', " ")),
        x_label: "peak adhesion μ (-)".into(),
        y_label: "stopping distance (m)".into(),
        series,
        y_top: None,
    }
}

/// Which vehicles slid under the default law: for each vehicle (front = 0) the highest μ of
/// the sweep at which it slid (0 where it never did), one series per train.
fn sliding_panel(points: &[Point]) -> Panel {
    let default_law = laws()[1].0;
    let series = trains()
        .iter()
        .map(|StudyTrain { name: train, .. }| {
            let vehicles = 103;
            let mut highest = vec![0.0; vehicles];
            for p in points.iter().filter(|p| p.train == *train && p.law == default_law) {
                for &v in &p.lockup_vehicles {
                    if let Some(h) = highest.get_mut(v) {
                        *h = f64::max(*h, p.mu);
                    }
                }
            }
            Series { label: train.to_string(), x: (0..vehicles).map(|v| v as f64).collect(), y: highest }
        })
        .collect();
    Panel {
        title: "Which vehicles slide (falling friction, default)".into(),
        x_label: "vehicle (front = 0; 3 locomotives, then the cars)".into(),
        y_label: "highest μ at which it slid (-)".into(),
        series,
        y_top: None,
    }
}

/// Runs the sweep, writes the figures and summaries into `out`, prints the summary.
pub fn run(out: &Path) -> Result<(), StudyError> {
    let points = run_all()?;
    write(out, &points)
}

/// Writes the figures and summaries of `points` into `out`, prints the summary.
pub fn write(out: &Path, points: &[Point]) -> Result<(), StudyError> {
    std::fs::create_dir_all(out).map_err(StudyError::io("creating", out))?;
    write_file(&out.join("slide_summary.csv"), &summary_csv(points))?;
    let md = summary_markdown(points);
    write_file(&out.join("slide_summary.md"), &md)?;
    print!("{md}");
    write_svg(
        &out.join("fig_slide_distance.svg"),
        "3 ES44AC + 100 covered hoppers from 80 km/h, air brake only: what a sliding wheel costs",
        &trains().iter().map(|t| distance_panel(points, t)).collect::<Vec<_>>(),
    )?;
    write_svg(
        &out.join("fig_slide_vehicles.svg"),
        "The cars that slide, and from which μ down",
        &[sliding_panel(points)],
    )?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn both_trains_have_three_locomotives_and_a_hundred_cars() {
        for train in trains() {
            let count: u64 = train.consist.as_array().unwrap().iter().map(|e| e["count"].as_u64().unwrap()).sum();
            assert_eq!(count, 103, "{}", train.name);
        }
    }

    #[test]
    fn every_request_parses() {
        for train in trains() {
            for (_, contact) in laws() {
                let r = request(&train, 0.1, &contact);
                super::super::runner::scenario(&r, Mode::AsGiven).expect("valid request");
            }
        }
    }
}
