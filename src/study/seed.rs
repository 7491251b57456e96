//! `ptc-brake study seed`: the chapter-4 and chapter-5 cases of the seed validation file, and
//! the control comparison of [`super::compare`].
//!
//! Every `ch4*` and `ch5*` case is run through the public request path (JSON →
//! [`crate::api::PredictRequest`] → [`crate::engine::Scenario`] →
//! [`crate::engine::predict()`]) exactly as given; the table
//! and the checks use those predictions. The traces and figures come from a second run of the
//! same request with a trace: for chapter 4 at a tighter tolerance ([`super::runner::TRACE_RTOL`]), kept from
//! when trace samples between implicit steps were interpolated and the interpolated wheel spin
//! gave spurious normalized-creep swings; for chapter 5 at the request's own tolerance, since
//! samples are now computed by a solver step from the last accepted state (see
//! `docs/study.md`). The study prints and writes:
//!
//! * `summary.csv`: one row per run (stopping distance and time, creep, lock-up, couplers,
//!   MRAC tracking);
//! * `checks.csv`: one row per case, computed beside reported, with the check verdict;
//! * `summary.md`: both tables in Markdown;
//! * `trace_<case>.csv`: the traces of every run of a case, one row per sample;
//! * `fig*.svg`: the chapter-4 figures (distance, speed, creep, coupler force against time) and
//!   the chapter-5 ones (y_p against y_m with μ, motor current or excitation frequency, braking
//!   torque, coupler forces, distance and speed);
//! * `comparison.*`, `trace_cmp_*.csv`, `fig_cmp_*.svg`: see [`super::compare`].

use super::cases::{self, Case, CasesFile};
use super::checks::check_case;
use super::error::StudyError;
use super::figures::write_figures;
use super::report::{checks_csv, summary_csv, summary_markdown, trace_csv, write_file};
use super::runner::{run_case, Run};
use std::path::Path;

/// The project's copy of the seed validation file, the cases the study runs unless told
/// otherwise (`validation/seed-cases.json`, embedded so the study runs from any directory).
pub const EMBEDDED_CASES: &str = include_str!("../../validation/seed-cases.json");

/// The cases file at `path`, or the embedded copy; with a name for messages.
fn cases_file(path: Option<&Path>) -> Result<(CasesFile, String), StudyError> {
    match path {
        Some(p) => Ok((cases::load(p)?, p.display().to_string())),
        None => {
            let file = serde_json::from_str(EMBEDDED_CASES).map_err(StudyError::json("parsing the embedded cases"))?;
            Ok((file, "the embedded validation/seed-cases.json".to_string()))
        }
    }
}

/// Runs the study, printing a table and writing CSV and SVG files into `out`.
pub fn run(cases_path: Option<&Path>, out: &Path) -> Result<(), StudyError> {
    let (file, origin) = cases_file(cases_path)?;
    std::fs::create_dir_all(out).map_err(StudyError::io("creating", out))?;
    let studied: Vec<&Case> = file.cases.iter().filter(|c| c.is_chapter_4() || c.is_chapter_5()).collect();
    if studied.is_empty() {
        return Err(StudyError::Check(format!("{origin} has no chapter-4 or chapter-5 (ch4*, ch5*) cases")));
    }
    let n_ch5 = studied.iter().filter(|c| c.is_chapter_5()).count();
    eprintln!("study seed: {} chapter-4 and {n_ch5} chapter-5 cases from {origin}", studied.len() - n_ch5);

    let mut runs = Vec::new();
    let mut checks = Vec::new();
    for case in &studied {
        let case_runs = run_case(case);
        checks.push(check_case(case, &file.cases, &case_runs));
        let refs: Vec<&Run> = case_runs.iter().collect();
        write_file(&out.join(format!("trace_{}.csv", case.id)), &trace_csv(&refs))?;
        runs.extend(case_runs);
    }

    write_file(&out.join("summary.csv"), &summary_csv(&runs))?;
    write_file(&out.join("checks.csv"), &checks_csv(&checks))?;
    let table = summary_markdown(&runs, &checks);
    write_file(&out.join("summary.md"), &table)?;
    let figures = write_figures(&runs, out)?;
    println!("{table}");
    let comparison = super::compare::run(&file, out);
    if let Ok(md) = &comparison {
        println!("Comparison of controls (no dissertation counterpart):\n\n{md}");
    }
    println!(
        "wrote summary.csv, checks.csv, summary.md, {} traces and {} figures to {}",
        studied.len(),
        figures.len(),
        out.display()
    );

    let errors: Vec<StudyError> = runs
        .iter()
        .flat_map(|r| {
            let as_given = r.outcome.as_ref().err().map(|e| e.clone().within(format!("{} {}", r.case_id, r.role)));
            let traced =
                r.traced.as_ref().err().map(|e| e.clone().within(format!("{} {} (trace run)", r.case_id, r.role)));
            as_given.into_iter().chain(traced)
        })
        .chain(comparison.err())
        .collect();
    if errors.is_empty() {
        Ok(())
    } else {
        Err(StudyError::Runs(errors))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_embedded_cases_parse_and_hold_every_studied_chapter() {
        let (file, name) = cases_file(None).unwrap();
        assert!(name.contains("embedded"));
        assert_eq!(file.cases.iter().filter(|c| c.is_chapter_4()).count(), 11);
        assert_eq!(file.cases.iter().filter(|c| c.is_chapter_5()).count(), 4);
    }

    #[test]
    fn a_missing_cases_file_is_named_in_the_error() {
        let e = cases_file(Some(Path::new("no/such/seed-cases.json"))).unwrap_err();
        assert!(e.to_string().contains("no/such/seed-cases.json"), "{e}");
    }
}
