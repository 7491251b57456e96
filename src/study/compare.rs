//! A comparison the dissertation did not make: on the same adhesion, MRAC with one
//! controller per axle, MRAC with the dissertation's single controller on the first
//! wheelset, the PID baseline and the fixed notches 1–3.
//!
//! The base is the `ch5.4.1-dc` request (4 cars, DC motors, 90 km/h); only the adhesion and
//! `braking.control` change. Two adhesions: that case's own μ-against-time profile, and
//! μ = 0.3 falling to 0.05 at t = 20 s. The "best safe notch" of an adhesion is the highest
//! notch 1–3 without wheel lock-up on it, found by running all three. When no notch is safe,
//! the figure shows instead the highest notch that is safe at the adhesion's initial μ held
//! constant (what a driver who saw the dry rail would pick), and the table says so.
//!
//! Writes `comparison.csv`, `comparison.md`, `trace_cmp_<adhesion>.csv` and
//! `fig_cmp_<adhesion>.svg`.

use super::cases::CasesFile;
use super::error::StudyError;
use super::figures::{write_figure, Quantity};
use super::report::{csv_field, md, opt, trace_csv, write_file, yes_no};
use super::runner::{run_request, Mode, Run};
use crate::engine::Prediction;
use serde_json::{json, Value};
use std::fmt::Write as _;
use std::path::Path;

/// The case whose request the comparison varies.
pub const BASE_CASE: &str = "ch5.4.1-dc";

/// One adhesion of the comparison.
struct AdhesionCase {
    /// File-name part, e.g. `time_profile`.
    name: &'static str,
    /// Human description.
    label: String,
    /// The request's `adhesion` value.
    adhesion: Value,
}

/// One control of the comparison: table label and the request's `braking.control` value.
fn contenders() -> Vec<(String, Value)> {
    let mut c = vec![
        ("MRAC per axle".to_string(), json!({"mrac": {}})),
        ("MRAC first axle".to_string(), json!({"mrac": {"arrangement": "first_axle"}})),
        ("PID".to_string(), json!({"pid": {}})),
    ];
    for n in 1..=3 {
        c.push((format!("notch {n}"), json!({ "notch": n })));
    }
    c
}

/// The first μ of an adhesion table, for the "safe at the initial μ" fallback.
fn initial_mu(adhesion: &Value) -> Option<f64> {
    adhesion
        .get("constant")
        .and_then(Value::as_f64)
        .or_else(|| adhesion.get("by_time_s").or_else(|| adhesion.get("by_distance_m"))?.get(0)?.get(1)?.as_f64())
}

fn with(base: &Value, adhesion: &Value, control: &Value) -> Value {
    let mut r = base.clone();
    r["adhesion"] = adhesion.clone();
    r["braking"]["control"] = control.clone();
    r
}

/// Whether a run stopped without lock-up.
fn safe(run: &Run) -> bool {
    matches!(&run.outcome, Ok(p) if p.stopped && !p.wheel_lockup)
}

/// The notch number of a `notch N` label.
fn notch_of(label: &str) -> Option<u8> {
    label.strip_prefix("notch ").and_then(|n| n.parse().ok())
}

/// The outcome of one adhesion.
struct Block {
    adhesion: AdhesionCase,
    runs: Vec<Run>,
    /// Highest notch without lock-up on this adhesion.
    best_safe_notch: Option<u8>,
    /// When there is none: the highest notch without lock-up at the initial μ held constant,
    /// and that run on this adhesion.
    fallback: Option<(u8, f64)>,
}

fn run_block(base: &Value, adhesion: AdhesionCase) -> Block {
    let runs: Vec<Run> = contenders()
        .into_iter()
        .map(|(label, control)| {
            let request = with(base, &adhesion.adhesion, &control);
            Run {
                case_id: format!("cmp-{}", adhesion.name),
                role: label,
                varies: control.to_string(),
                outcome: run_request(&request, Mode::AsGiven),
                traced: run_request(&request, Mode::Traced),
            }
        })
        .collect();
    let best_safe_notch = runs.iter().filter(|r| safe(r)).filter_map(|r| notch_of(&r.role)).max();
    let fallback = match (best_safe_notch, initial_mu(&adhesion.adhesion)) {
        (None, Some(mu0)) => (1..=3u8)
            .rev()
            .find(|&n| {
                let r = with(base, &json!({ "constant": mu0 }), &json!({ "notch": n }));
                matches!(run_request(&r, Mode::AsGiven), Ok(p) if p.stopped && !p.wheel_lockup)
            })
            .map(|n| (n, mu0)),
        _ => None,
    };
    Block { adhesion, runs, best_safe_notch, fallback }
}

fn note(block: &Block, run: &Run) -> String {
    let n = notch_of(&run.role);
    match (n, block.best_safe_notch, block.fallback) {
        (Some(n), Some(best), _) if n == best => "best safe notch".into(),
        (Some(n), None, Some((f, mu0))) if n == f => format!("no notch is safe here; highest safe at μ {mu0} held"),
        _ => String::new(),
    }
}

fn csv(blocks: &[Block]) -> String {
    let mut s = String::from(
        "adhesion,control,stopping_distance_m,stopping_time_s,max_normalized_creep,max_creepage,\
         adhesion_limit_time_s,wheel_lockup,tracking_rms,note,error\n",
    );
    for b in blocks {
        for r in &b.runs {
            let head = format!("{},{}", csv_field(b.adhesion.name), csv_field(&r.role));
            let _ = match &r.outcome {
                Ok(p) => writeln!(
                    s,
                    "{head},{},{},{:.4},{:.5},{:.3},{},{},{},",
                    opt(p.stopping_distance_m, 2),
                    opt(p.stopping_time_s, 2),
                    p.max_normalized_creep,
                    p.max_creepage,
                    p.adhesion_limit_time_s,
                    p.wheel_lockup,
                    opt(p.controller.as_ref().and_then(|c| c.tracking_rms), 5),
                    csv_field(&note(b, r)),
                ),
                Err(e) => writeln!(s, "{head},,,,,,,,,,{}", csv_field(&e.to_string())),
            };
        }
    }
    s
}

fn markdown(blocks: &[Block]) -> String {
    let mut s = String::new();
    for b in blocks {
        let _ = writeln!(s, "**{}** (base request `{BASE_CASE}`, DC motors)\n", b.adhesion.label);
        s.push_str(
            "| control | stopping distance (m) | stopping time (s) | max normalized creep (-) | max creepage (-) | \
             at adhesion limit (s) | lock-up | tracking RMS (-) | note |\n|---|---:|---:|---:|---:|---:|---|---:|---|\n",
        );
        for r in &b.runs {
            let _ = match &r.outcome {
                Ok(p) => writeln!(
                    s,
                    "| {} | {} | {} | {:.3} | {:.4} | {:.3} | {} | {} | {} |",
                    md(&r.role),
                    p.stopping_distance_m.map(|d| format!("{d:.1}")).unwrap_or_else(|| "did not stop".into()),
                    opt(p.stopping_time_s, 1),
                    p.max_normalized_creep,
                    p.max_creepage,
                    p.adhesion_limit_time_s,
                    yes_no(p.wheel_lockup),
                    opt(p.controller.as_ref().and_then(|c| c.tracking_rms), 4),
                    md(&note(b, r)),
                ),
                Err(e) => writeln!(s, "| {} | not run: {} | | | | | | | |", md(&r.role), md(&e.to_string())),
            };
        }
        let best = match b.best_safe_notch {
            Some(n) => format!("best safe notch: {n}"),
            None => "best safe notch: none (every notch locks up)".into(),
        };
        let _ = writeln!(s, "\n{best}\n");
    }
    s
}

/// The runs a block's figure shows, with legend labels: both MRAC arrangements, PID, and the
/// best safe notch (or the fallback notch); a run that failed is left out.
fn plotted(block: &Block) -> Vec<(&Prediction, String)> {
    let notch = block.best_safe_notch.or(block.fallback.map(|(n, _)| n));
    block
        .runs
        .iter()
        .filter(|r| notch_of(&r.role).is_none() || notch_of(&r.role) == notch)
        .filter_map(|r| {
            let p = r.traced.as_ref().ok()?;
            let lock = format!(
                "{}, max creepage {:.1} %",
                if p.wheel_lockup { "locks up" } else { "no lock-up" },
                100.0 * p.max_creepage
            );
            let label = match (notch_of(&r.role), block.best_safe_notch) {
                (Some(_), Some(_)) => format!("{}, best safe ({lock})", r.role),
                (Some(_), None) => {
                    format!("{}, safe at μ {} held ({lock})", r.role, block.fallback.map_or(0.0, |f| f.1))
                }
                _ => format!("{} ({lock})", r.role),
            };
            Some((p, label))
        })
        .collect()
}

/// Runs the comparison into `out`; returns the Markdown tables.
pub fn run(file: &CasesFile, out: &Path) -> Result<String, StudyError> {
    let base_case = file.cases.iter().find(|c| c.id == BASE_CASE).ok_or(format!("no case {BASE_CASE} in the file"))?;
    let base = base_case.request.clone().ok_or(format!("{BASE_CASE} has no request"))?;
    let profile = base.get("adhesion").cloned().ok_or(format!("{BASE_CASE} has no adhesion"))?;
    let adhesions = [
        AdhesionCase {
            name: "time_profile",
            label: format!("μ against time of `{BASE_CASE}` (Figure 5.14 stand-in)"),
            adhesion: profile,
        },
        AdhesionCase {
            name: "mu_fall",
            label: "μ = 0.3 falling to 0.05 at t = 20 s (step)".to_string(),
            adhesion: json!({"by_time_s": [[0, 0.3], [20, 0.05]], "interpolation": "step"}),
        },
    ];
    let blocks: Vec<Block> = adhesions.into_iter().map(|a| run_block(&base, a)).collect();

    for b in &blocks {
        let refs: Vec<&Run> = b.runs.iter().collect();
        write_file(&out.join(format!("trace_cmp_{}.csv", b.adhesion.name)), &trace_csv(&refs))?;
        let selected = plotted(b);
        let selected: Vec<(&Prediction, &str)> = selected.iter().map(|(p, l)| (*p, l.as_str())).collect();
        let caption =
            format!("Control compared on {}, 4 cars, DC, 90 km/h (no dissertation counterpart)", b.adhesion.label)
                .replace('`', "");
        write_figure(
            &out.join(format!("fig_cmp_{}.svg", b.adhesion.name)),
            &caption,
            &selected,
            &[Quantity::Distance, Quantity::Speed, Quantity::FirstAxleCreep, Quantity::MaxCreep],
        )?;
    }
    write_file(&out.join("comparison.csv"), &csv(&blocks))?;
    let md = markdown(&blocks);
    write_file(&out.join("comparison.md"), &md)?;

    let errors: Vec<StudyError> = blocks
        .iter()
        .flat_map(|b| b.runs.iter().map(move |r| (b, r)))
        .filter_map(|(b, r)| {
            r.outcome.as_ref().err().map(|e| e.clone().within(format!("comparison {} {}", b.adhesion.name, r.role)))
        })
        .collect();
    if errors.is_empty() {
        Ok(md)
    } else {
        Err(StudyError::Runs(errors))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn initial_mu_reads_tables_and_constants() {
        assert_eq!(initial_mu(&json!({"by_time_s": [[0, 0.3], [20, 0.05]]})), Some(0.3));
        assert_eq!(initial_mu(&json!({"constant": 0.2})), Some(0.2));
        assert_eq!(initial_mu(&json!({"curtius_kniffler": {}})), None);
    }

    #[test]
    fn notch_labels_parse() {
        assert_eq!(notch_of("notch 3"), Some(3));
        assert_eq!(notch_of("MRAC per axle"), None);
    }
}
