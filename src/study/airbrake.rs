//! `ptc-brake study airbrake`: the automatic air brake (airbrake.md) on a 100-car train. One
//! train of 3 SD90MAC and 100 loaded Table 4.1 wagons, from 80 km/h on μ = 0.25, level and
//! straight, stopped by its air brake alone (`dynamic_brake: false`, so the differences are the
//! pneumatic brake's): an emergency and a full-service application vented from the head end,
//! full service with ECP, and full service with the third locomotive mid-train as distributed
//! power, with and without its radio. Written: a summary (CSV and Markdown) and three figures,
//! brake-cylinder pressure along the train, speed against distance, and the run-in coupler
//! forces.

use super::error::StudyError;
use super::plot::{write_svg, Panel, Series};
use super::report::write_file;
use super::runner::{run_request, Mode};
use crate::engine::prediction::Prediction;
use serde_json::{json, Value};
use std::fmt::Write as _;
use std::path::Path;

/// Initial speed (km/h).
pub const SPEED_KMH: f64 = 80.0;
/// Adhesion coefficient (-).
pub const MU: f64 = 0.25;
/// Loaded wagons (-).
pub const WAGONS: u32 = 100;
/// One curve of a run, abscissae and ordinates.
type Curve = (Vec<f64>, Vec<f64>);

/// Times at which the pressure along the train is drawn (s).
const PRESSURE_TIMES_S: [f64; 5] = [2.0, 5.0, 10.0, 20.0, 40.0];

/// Where the locomotives are.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Power {
    /// All three at the head end.
    HeadEnd,
    /// Two at the head end, one after the 50th wagon.
    Distributed,
}

/// One run of the study.
#[derive(Clone, Debug)]
pub struct Variant {
    /// Short name, for files and legends.
    pub name: &'static str,
    /// The request's `braking.pneumatic`.
    pub pneumatic: Value,
    /// Locomotive placement.
    pub power: Power,
}

/// The five runs, in the order of the summary.
pub fn variants() -> Vec<Variant> {
    let v = |name, pneumatic, power| Variant { name, pneumatic, power };
    vec![
        v("emergency", json!({"application": "emergency"}), Power::HeadEnd),
        v("full service", json!({"application": "full_service"}), Power::HeadEnd),
        v("full service + ECP", json!({"application": "full_service", "ecp": true}), Power::HeadEnd),
        v("full service + DP radio", json!({"application": "full_service"}), Power::Distributed),
        v(
            "full service + DP without radio",
            json!({"application": "full_service", "dp_radio": false}),
            Power::Distributed,
        ),
    ]
}

/// The request of one variant.
pub fn request(v: &Variant) -> Value {
    let half = WAGONS / 2;
    let consist = match v.power {
        Power::HeadEnd => json!([
            {"preset": "locomotive_sd90mac", "count": 3},
            {"preset": "wagon_loaded", "count": WAGONS}
        ]),
        Power::Distributed => json!([
            {"preset": "locomotive_sd90mac", "count": 2},
            {"preset": "wagon_loaded", "count": half},
            {"preset": "locomotive_sd90mac", "count": 1},
            {"preset": "wagon_loaded", "count": WAGONS - half}
        ]),
    };
    json!({
        "consist": consist,
        "initial_speed_kmh": SPEED_KMH,
        "adhesion": {"constant": MU},
        "braking": {"dynamic_brake": false, "pneumatic": v.pneumatic},
    })
}

/// A variant with its traced prediction.
pub struct Outcome {
    /// What ran.
    pub variant: Variant,
    /// What it gave.
    pub prediction: Prediction,
}

/// Largest compression over the whole train per trace sample (kN, positive).
fn buff_over_time(p: &Prediction) -> Vec<f64> {
    p.trace.as_ref().map_or_else(Vec::new, |t| {
        t.coupler_force_kn.iter().map(|row| -row.iter().copied().fold(0.0, f64::min)).collect()
    })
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

/// The summary as CSV.
pub fn summary_csv(outcomes: &[Outcome]) -> String {
    let mut s = String::from(
        "run,stopped,stopping_distance_m,stopping_time_s,propagation_to_rear_s,max_cylinder_kpa,max_buff_kn,max_draft_kn,lockup_vehicles\n",
    );
    for o in outcomes {
        let p = &o.prediction;
        let pn = p.pneumatic.as_ref();
        let (buff, draft) = envelope_peaks(p);
        let _ = writeln!(
            s,
            "{},{},{},{},{},{},{:.1},{:.1},{}",
            o.variant.name,
            p.stopped,
            p.stopping_distance_m.map_or(String::new(), |d| format!("{d:.1}")),
            p.stopping_time_s.map_or(String::new(), |t| format!("{t:.1}")),
            pn.map_or(String::new(), |x| format!("{:.2}", x.propagation_to_rear_s)),
            pn.map_or(String::new(), |x| format!("{:.0}", x.max_cylinder_kpa)),
            buff,
            draft,
            p.lockup_vehicles.len()
        );
    }
    s
}

/// Largest buff and draft over every coupler (kN, both positive).
fn envelope_peaks(p: &Prediction) -> (f64, f64) {
    p.coupler_envelope.iter().fold((0.0, 0.0), |(b, d), c| (b.max(c.max_buff_kn.abs()), d.max(c.max_draft_kn)))
}

/// The summary as a Markdown table (docs/study.md quotes it).
pub fn summary_markdown(outcomes: &[Outcome]) -> String {
    let mut s = String::from(
        "| run | stop (m) | time (s) | application reaches the rear (s) | peak cylinder (kPa) | peak buff (kN) | peak draft (kN) | vehicles that slid |\n|---|---:|---:|---:|---:|---:|---:|---:|\n",
    );
    for o in outcomes {
        let p = &o.prediction;
        let pn = p.pneumatic.as_ref();
        let (buff, draft) = envelope_peaks(p);
        let _ = writeln!(
            s,
            "| {} | {} | {} | {} | {} | {:.0} | {:.0} | {} |",
            o.variant.name,
            p.stopping_distance_m.map_or("did not stop".into(), |d| format!("{d:.1}")),
            p.stopping_time_s.map_or("–".into(), |t| format!("{t:.1}")),
            pn.map_or("–".into(), |x| format!("{:.2}", x.propagation_to_rear_s)),
            pn.map_or("–".into(), |x| format!("{:.0}", x.max_cylinder_kpa)),
            buff,
            draft,
            p.lockup_vehicles.len()
        );
    }
    s
}

/// The trace sample nearest to `t` (index).
fn nearest_sample(time_s: &[f64], t: f64) -> Option<usize> {
    (0..time_s.len()).min_by(|&a, &b| (time_s[a] - t).abs().total_cmp(&(time_s[b] - t).abs()))
}

/// A quantity along the train at each of `times` (the trace samples nearest them): one series
/// per time, `rows[sample][k]` against k + `first`.
pub(crate) fn along_the_train(time_s: &[f64], rows: &[Vec<f64>], times: &[f64], first: usize) -> Vec<Series> {
    times
        .iter()
        .filter_map(|&t| {
            let row = rows.get(nearest_sample(time_s, t)?)?;
            Some(Series {
                label: format!("t = {t} s"),
                x: (first..first + row.len()).map(|v| v as f64).collect(),
                y: row.clone(),
            })
        })
        .collect()
}

/// Pressure along the train at [`PRESSURE_TIMES_S`], one panel.
fn pressure_panel(o: &Outcome) -> Panel {
    let series = o
        .prediction
        .trace
        .as_ref()
        .map(|tr| along_the_train(&tr.time_s, &tr.cylinder_kpa, &PRESSURE_TIMES_S, 0))
        .unwrap_or_default();
    Panel {
        title: o.variant.name.to_string(),
        x_label: "vehicle (front = 0)".into(),
        y_label: "brake-cylinder pressure (kPa)".into(),
        series,
        y_top: None,
    }
}

/// Writes the figures and summaries into `out`, prints the summary.
pub fn run(out: &Path) -> Result<(), StudyError> {
    std::fs::create_dir_all(out).map_err(StudyError::io("creating", out))?;
    let outcomes = run_all()?;
    write_file(&out.join("airbrake_summary.csv"), &summary_csv(&outcomes))?;
    let md = summary_markdown(&outcomes);
    write_file(&out.join("airbrake_summary.md"), &md)?;
    print!("{md}");
    let by = |name: &str| outcomes.iter().find(|o| o.variant.name == name);
    let pressure: Vec<Panel> = ["full service", "full service + DP radio", "emergency"]
        .iter()
        .filter_map(|n| by(n))
        .map(pressure_panel)
        .collect();
    write_svg(
        &out.join("fig_air_cylinders.svg"),
        "Brake-cylinder pressure along a 103-vehicle train: head-end venting, distributed power, emergency",
        &pressure,
    )?;
    let traced = |f: &dyn Fn(&Outcome) -> Option<Curve>| -> Vec<Series> {
        outcomes.iter().filter_map(|o| f(o).map(|(x, y)| Series { label: o.variant.name.to_string(), x, y })).collect()
    };
    write_svg(
        &out.join("fig_air_speed_distance.svg"),
        "3 SD90MAC + 100 loaded wagons from 80 km/h on μ 0.25, air brake only",
        &[
            Panel {
                title: "Speed against distance".into(),
                x_label: "distance (m)".into(),
                y_label: "speed (km/h)".into(),
                series: traced(&|o| o.prediction.trace.as_ref().map(|t| (t.distance_m.clone(), t.speed_kmh.clone()))),
                y_top: None,
            },
            Panel {
                title: "Retarding force of every shoe".into(),
                x_label: "time (s)".into(),
                y_label: "shoe force (MN)".into(),
                series: traced(&|o| {
                    o.prediction
                        .trace
                        .as_ref()
                        .map(|t| (t.time_s.clone(), t.shoe_force_kn.iter().map(|f| f / 1000.0).collect()))
                }),
                y_top: None,
            },
        ],
    )?;
    write_svg(
        &out.join("fig_air_runin.svg"),
        "Run-in: coupler compression as the application travels back along the train",
        &[
            Panel {
                title: "Largest compression in the train".into(),
                x_label: "time (s)".into(),
                y_label: "buff force (kN)".into(),
                series: traced(&|o| {
                    o.prediction.trace.as_ref().map(|t| (t.time_s.clone(), buff_over_time(&o.prediction)))
                }),
                y_top: None,
            },
            Panel {
                title: "Peak compression of each coupler".into(),
                x_label: "coupler (1 behind the first vehicle)".into(),
                y_label: "buff force (kN)".into(),
                series: traced(&|o| {
                    let env = &o.prediction.coupler_envelope;
                    Some((
                        env.iter().map(|c| c.coupler as f64).collect(),
                        env.iter().map(|c| c.max_buff_kn.abs()).collect(),
                    ))
                }),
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
    fn both_placements_carry_the_same_train() {
        for v in variants() {
            assert_eq!(super::super::vehicles_in(&request(&v)), 103, "{}", v.name);
        }
    }

    #[test]
    fn nearest_sample_picks_the_closest_time() {
        assert_eq!(nearest_sample(&[0.0, 0.1, 0.2], 0.14), Some(1));
        assert_eq!(nearest_sample(&[], 1.0), None);
    }
}
