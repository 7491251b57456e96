//! The study's tables: CSV and Markdown of the runs and checks, and the traces as CSV.

use super::checks::CheckOutcome;
use super::error::StudyError;
use super::runner::Run;
use std::fmt::Write as _;
use std::path::Path;

/// `yes` or `no`.
pub fn yes_no(b: bool) -> &'static str {
    if b {
        "yes"
    } else {
        "no"
    }
}

/// Quotes a CSV field when it needs it.
pub fn csv_field(s: &str) -> String {
    if s.contains([',', '"', '\n']) {
        format!("\"{}\"", s.replace('"', "\"\""))
    } else {
        s.to_string()
    }
}

/// A number with `decimals` decimals, or nothing.
pub fn opt(v: Option<f64>, decimals: usize) -> String {
    v.map(|x| format!("{x:.decimals$}")).unwrap_or_default()
}

/// Writes `text` to `path`, naming the path in the error.
pub fn write_file(path: &Path, text: &str) -> Result<(), StudyError> {
    std::fs::write(path, text).map_err(StudyError::io("writing", path))
}

/// One row per run: stopping distance and time, creep, lock-up, couplers, tracking.
pub fn summary_csv(runs: &[Run]) -> String {
    let mut s = String::from(
        "case,run,varies,stopped,stopping_distance_m,stopping_time_s,max_normalized_creep,wheel_lockup,\
         max_creepage,adhesion_limit_time_s,max_coupler_force_kn,solver_steps,solver_states,tracking_rms,\
         worst_tracking_rms,controller_saturated_time_s,error\n",
    );
    for r in runs {
        let head = format!("{},{},{}", csv_field(&r.case_id), csv_field(&r.role), csv_field(&r.varies));
        let _ = match &r.outcome {
            Ok(p) => writeln!(
                s,
                "{head},{},{},{},{:.4},{},{:.6},{:.3},{:.2},{},{},{},{},{},",
                p.stopped,
                opt(p.stopping_distance_m, 3),
                opt(p.stopping_time_s, 3),
                p.max_normalized_creep,
                p.wheel_lockup,
                p.max_creepage,
                p.adhesion_limit_time_s,
                p.max_coupler_force_kn,
                p.solver.steps,
                p.solver.states,
                opt(p.controller.as_ref().and_then(|c| c.tracking_rms), 5),
                opt(p.controller.as_ref().and_then(|c| c.worst_tracking_rms), 5),
                opt(p.controller.as_ref().map(|c| c.saturated_time_s), 2),
            ),
            Err(e) => writeln!(s, "{head},,,,,,,,,,,,,,{}", csv_field(&e.to_string())),
        };
    }
    s
}

/// One row per case: computed beside reported, with the verdict.
pub fn checks_csv(checks: &[CheckOutcome]) -> String {
    let mut s = String::from("case,computed,reported,verdict,check\n");
    for c in checks {
        let _ = writeln!(
            s,
            "{},{},{},{},{}",
            csv_field(&c.case_id),
            csv_field(&c.computed),
            csv_field(&c.reported),
            csv_field(&c.verdict.to_string()),
            csv_field(&c.check)
        );
    }
    s
}

/// Escapes a Markdown table cell.
pub fn md(s: &str) -> String {
    s.replace('|', "\\|")
}

/// The runs and checks tables in Markdown.
pub fn summary_markdown(runs: &[Run], checks: &[CheckOutcome]) -> String {
    let mut s = String::from(
        "| case | run | varies | stopping distance (m) | stopping time (s) | max normalized creep (-) | lock-up | max coupler force (kN) | tracking RMS (-) |\n\
         |---|---|---|---:|---:|---:|---|---:|---:|\n",
    );
    for r in runs {
        let _ = match &r.outcome {
            Ok(p) => writeln!(
                s,
                "| {} | {} | {} | {} | {} | {:.3} | {} | {:.1} | {} |",
                md(&r.case_id),
                md(&r.role),
                md(&r.varies),
                p.stopping_distance_m.map(|d| format!("{d:.1}")).unwrap_or_else(|| "did not stop".into()),
                opt(p.stopping_time_s, 1),
                p.max_normalized_creep,
                yes_no(p.wheel_lockup),
                p.max_coupler_force_kn,
                opt(p.controller.as_ref().and_then(|c| c.tracking_rms), 4),
            ),
            Err(e) => {
                writeln!(
                    s,
                    "| {} | {} | {} | error: {} | | | | | |",
                    md(&r.case_id),
                    md(&r.role),
                    md(&r.varies),
                    md(&e.to_string())
                )
            }
        };
    }
    s.push_str("\n| case | computed | reported | verdict |\n|---|---|---|---|\n");
    for c in checks {
        let _ = writeln!(
            s,
            "| {} | {} | {} | {} |",
            md(&c.case_id),
            md(&c.computed),
            md(&c.reported),
            md(&c.verdict.to_string())
        );
    }
    s
}

/// The traces of a case's runs, one row per sample, coupler columns up to the longest train.
pub fn trace_csv(runs: &[&Run]) -> String {
    let couplers = runs
        .iter()
        .filter_map(|r| r.traced.as_ref().ok()?.trace.as_ref()?.coupler_force_kn.first().map(Vec::len))
        .max()
        .unwrap_or(0);
    let mut s = String::from(
        "run,varies,time_s,distance_m,speed_kmh,braking_torque_nm,motor_current_a,excitation_frequency_hz,\
         normalized_creep,max_normalized_creep,mu,creepage,reference_output,reference_input,command,phi1,phi2",
    );
    for k in 1..=couplers {
        let _ = write!(s, ",coupler_{k}_force_kn");
    }
    s.push('\n');
    for r in runs {
        let Some(tr) = r.traced.as_ref().ok().and_then(|p| p.trace.as_ref()) else { continue };
        let at = |v: &Vec<f64>, i: usize| v.get(i).map(|x| format!("{x}")).unwrap_or_default();
        for i in 0..tr.time_s.len() {
            let _ = write!(
                s,
                "{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{}",
                csv_field(&r.role),
                csv_field(&r.varies),
                at(&tr.time_s, i),
                at(&tr.distance_m, i),
                at(&tr.speed_kmh, i),
                at(&tr.braking_torque_nm, i),
                at(&tr.motor_current_a, i),
                at(&tr.excitation_frequency_hz, i),
                at(&tr.normalized_creep, i),
                at(&tr.max_normalized_creep, i),
                at(&tr.mu, i),
                at(&tr.creepage, i),
                at(&tr.reference_output, i),
                at(&tr.reference_input, i),
                at(&tr.command, i),
                at(&tr.phi1, i),
                at(&tr.phi2, i),
            );
            let row = tr.coupler_force_kn.get(i);
            for k in 0..couplers {
                let _ = write!(s, ",{}", row.and_then(|c| c.get(k)).map(|x| format!("{x}")).unwrap_or_default());
            }
            s.push('\n');
        }
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn csv_fields_are_quoted_when_needed() {
        assert_eq!(csv_field("a,b"), "\"a,b\"");
        assert_eq!(csv_field("say \"x\""), "\"say \"\"x\"\"\"");
        assert_eq!(csv_field("plain"), "plain");
    }
}
