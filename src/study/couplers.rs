//! `ptc-brake study couplers`: the in-train forces of a 100-car train on friction draft gears
//! (docs/couplers.md). 3 ES44AC and 100 loaded 286k covered hoppers from 80 km/h on μ 0.3,
//! level and straight, stopped by the air brake alone, the standard draft gear behind every
//! coupling's slack: the brake vented from the head end, with the third locomotive mid-train
//! as radio-linked distributed power, and ECP, each in emergency and in full service. Written:
//! a summary (CSV and Markdown) with each run's peak buff and draft, where and when, and three
//! figures: the coupler force along the train at five times, the largest buff and draft in
//! the train over time, and each coupler's peaks.

use super::airbrake::along_the_train;
use super::error::StudyError;
use super::plot::{write_svg, Panel, Series};
use super::report::write_file;
use super::runner::{run_request, Mode};
use crate::engine::prediction::{CouplerPeak, Prediction};
use serde_json::{json, Value};
use std::fmt::Write as _;
use std::path::Path;

/// Initial speed (km/h).
pub const SPEED_KMH: f64 = 80.0;
/// Adhesion coefficient (-): no car slides.
pub const MU: f64 = 0.3;
/// Loaded cars (-).
pub const CARS: u32 = 100;
/// Times at which the force along the train is drawn (s).
const ALONG_TIMES_S: [f64; 5] = [3.0, 6.0, 10.0, 20.0, 40.0];

/// How the brake reaches the cars.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Arrangement {
    /// Vented from the lead locomotive, three at the head end.
    HeadEnd,
    /// Two at the head end, one after the 50th car venting too by radio.
    Distributed,
    /// Electronically controlled: every car at once.
    Ecp,
}

/// One run of the study.
#[derive(Clone, Debug)]
pub struct Variant {
    /// Short name, for files and legends.
    pub name: &'static str,
    /// How the brake reaches the cars.
    pub arrangement: Arrangement,
    /// `emergency` or `full_service`.
    pub application: &'static str,
}

/// The six runs, in the order of the summary.
pub fn variants() -> Vec<Variant> {
    let v = |name, arrangement, application| Variant { name, arrangement, application };
    vec![
        v("head end: emergency", Arrangement::HeadEnd, "emergency"),
        v("DP: emergency", Arrangement::Distributed, "emergency"),
        v("ECP: emergency", Arrangement::Ecp, "emergency"),
        v("head end: full service", Arrangement::HeadEnd, "full_service"),
        v("DP: full service", Arrangement::Distributed, "full_service"),
        v("ECP: full service", Arrangement::Ecp, "full_service"),
    ]
}

/// The request of one variant.
pub fn request(v: &Variant) -> Value {
    let half = CARS / 2;
    let consist = match v.arrangement {
        Arrangement::HeadEnd | Arrangement::Ecp => json!([
            {"preset": "locomotive_es44ac", "count": 3},
            {"preset": "covered_hopper_loaded", "count": CARS}
        ]),
        Arrangement::Distributed => json!([
            {"preset": "locomotive_es44ac", "count": 2},
            {"preset": "covered_hopper_loaded", "count": half},
            {"preset": "locomotive_es44ac", "count": 1},
            {"preset": "covered_hopper_loaded", "count": CARS - half}
        ]),
    };
    let ecp = v.arrangement == Arrangement::Ecp;
    json!({
        "consist": consist,
        "initial_speed_kmh": SPEED_KMH,
        "adhesion": {"constant": MU},
        "braking": {"dynamic_brake": false, "pneumatic": {"application": v.application, "ecp": ecp}},
        "model": {"coupler": {"draft_gear": {}}}
    })
}

/// A variant with its traced prediction.
pub struct Outcome {
    /// What ran.
    pub variant: Variant,
    /// What it gave.
    pub prediction: Prediction,
}

/// Runs every variant with a trace.
pub fn run_all() -> Result<Vec<Outcome>, StudyError> {
    variants()
        .into_iter()
        .map(|variant| {
            let prediction = run_request(&request(&variant), Mode::Traced).map_err(|e| e.within(variant.name))?;
            Ok(Outcome { variant, prediction })
        })
        .collect()
}

/// The coupler of the largest buff and the one of the largest draft; none where no coupler
/// ever was (an ECP train's cars brake together and never push on the ones ahead).
fn peaks(p: &Prediction) -> (Option<&CouplerPeak>, Option<&CouplerPeak>) {
    let env = &p.coupler_envelope;
    (
        env.iter()
            .filter(|c| c.max_buff_kn.abs() > 0.0)
            .max_by(|a, b| a.max_buff_kn.abs().total_cmp(&b.max_buff_kn.abs())),
        env.iter().filter(|c| c.max_draft_kn > 0.0).max_by(|a, b| a.max_draft_kn.total_cmp(&b.max_draft_kn)),
    )
}

/// The summary as CSV.
pub fn summary_csv(outcomes: &[Outcome]) -> String {
    let mut s = String::from(
        "run,stopping_distance_m,max_buff_kn,max_buff_coupler,max_buff_time_s,max_draft_kn,max_draft_coupler,max_draft_time_s\n",
    );
    for o in outcomes {
        let p = &o.prediction;
        let (b, d) = peaks(p);
        let _ = writeln!(
            s,
            "{},{},{},{},{},{},{},{}",
            o.variant.name,
            p.stopping_distance_m.map_or(String::new(), |d| format!("{d:.1}")),
            b.map_or(String::new(), |c| format!("{:.1}", c.max_buff_kn.abs())),
            b.map_or(String::new(), |c| c.coupler.to_string()),
            b.map_or(String::new(), |c| format!("{:.1}", c.max_buff_time_s)),
            d.map_or(String::new(), |c| format!("{:.1}", c.max_draft_kn)),
            d.map_or(String::new(), |c| c.coupler.to_string()),
            d.map_or(String::new(), |c| format!("{:.1}", c.max_draft_time_s)),
        );
    }
    s
}

/// The summary as a Markdown table (docs/study.md quotes it).
pub fn summary_markdown(outcomes: &[Outcome]) -> String {
    let mut s = String::from(
        "| run | stop (m) | peak buff (kN) | at coupler | at (s) | peak draft (kN) | at coupler | at (s) |\n|---|---:|---:|---:|---:|---:|---:|---:|\n",
    );
    for o in outcomes {
        let p = &o.prediction;
        let (b, d) = peaks(p);
        let cell = |c: Option<&CouplerPeak>, f: &dyn Fn(&CouplerPeak) -> String| c.map_or("–".into(), f);
        let _ = writeln!(
            s,
            "| {} | {} | {} | {} | {} | {} | {} | {} |",
            o.variant.name,
            p.stopping_distance_m.map_or("did not stop".into(), |d| format!("{d:.1}")),
            cell(b, &|c| format!("{:.0}", c.max_buff_kn.abs())),
            cell(b, &|c| c.coupler.to_string()),
            cell(b, &|c| format!("{:.1}", c.max_buff_time_s)),
            cell(d, &|c| format!("{:.0}", c.max_draft_kn)),
            cell(d, &|c| c.coupler.to_string()),
            cell(d, &|c| format!("{:.1}", c.max_draft_time_s)),
        );
    }
    s
}

/// The coupler force along the train at [`ALONG_TIMES_S`] (kN, buff negative), one panel.
fn along_panel(o: &Outcome) -> Panel {
    let series = o
        .prediction
        .trace
        .as_ref()
        .map(|tr| along_the_train(&tr.time_s, &tr.coupler_force_kn, &ALONG_TIMES_S, 1))
        .unwrap_or_default();
    Panel {
        title: o.variant.name.to_string(),
        x_label: "coupler (1 behind the first vehicle)".into(),
        y_label: "coupler force (kN, buff < 0)".into(),
        series,
        y_top: None,
    }
}

/// Writes the figures and summaries into `out`, prints the summary.
pub fn run(out: &Path) -> Result<(), StudyError> {
    std::fs::create_dir_all(out).map_err(StudyError::io("creating", out))?;
    let outcomes = run_all()?;
    write_file(&out.join("couplers_summary.csv"), &summary_csv(&outcomes))?;
    let md = summary_markdown(&outcomes);
    write_file(&out.join("couplers_summary.md"), &md)?;
    print!("{md}");
    write_svg(
        &out.join("fig_couplers_along.svg"),
        "Coupler force along 3 ES44AC + 100 loaded hoppers on draft gears, from 80 km/h",
        &outcomes.iter().map(along_panel).collect::<Vec<_>>(),
    )?;
    let traced = |f: &dyn Fn(&[f64]) -> f64| -> Vec<Series> {
        outcomes
            .iter()
            .filter_map(|o| {
                let t = o.prediction.trace.as_ref()?;
                Some(Series {
                    label: o.variant.name.to_string(),
                    x: t.time_s.clone(),
                    y: t.coupler_force_kn.iter().map(|row| f(row)).collect(),
                })
            })
            .collect()
    };
    write_svg(
        &out.join("fig_couplers_time.svg"),
        "Run-in and run-out: the largest coupler forces in the train over time",
        &[
            Panel {
                title: "Largest buff".into(),
                x_label: "time (s)".into(),
                y_label: "buff force (kN)".into(),
                series: traced(&|row| -row.iter().copied().fold(0.0, f64::min)),
                y_top: None,
            },
            Panel {
                title: "Largest draft".into(),
                x_label: "time (s)".into(),
                y_label: "draft force (kN)".into(),
                series: traced(&|row| row.iter().copied().fold(0.0, f64::max)),
                y_top: None,
            },
        ],
    )?;
    let envelope = |f: &dyn Fn(&CouplerPeak) -> f64| -> Vec<Series> {
        outcomes
            .iter()
            .map(|o| {
                let env = &o.prediction.coupler_envelope;
                Series {
                    label: o.variant.name.to_string(),
                    x: env.iter().map(|c| c.coupler as f64).collect(),
                    y: env.iter().map(f).collect(),
                }
            })
            .collect()
    };
    write_svg(
        &out.join("fig_couplers_envelope.svg"),
        "Each coupler's peak buff and draft over the stop",
        &[
            Panel {
                title: "Peak buff".into(),
                x_label: "coupler".into(),
                y_label: "buff force (kN)".into(),
                series: envelope(&|c| c.max_buff_kn.abs()),
                y_top: None,
            },
            Panel {
                title: "Peak draft".into(),
                x_label: "coupler".into(),
                y_label: "draft force (kN)".into(),
                series: envelope(&|c| c.max_draft_kn),
                y_top: None,
            },
        ],
    )?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_arrangement_carries_the_same_train() {
        for v in variants() {
            assert_eq!(super::super::vehicles_in(&request(&v)), 103, "{}", v.name);
        }
    }
}
