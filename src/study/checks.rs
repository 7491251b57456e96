//! A case's `check`, evaluated on its runs: what was computed, beside what was reported.

use super::cases::{self, Case, Check};
use super::error::StudyError;
use super::report::yes_no;
use super::runner::Run;
use crate::engine::Prediction;
use serde_json::Value;

/// Pass, fail, or why neither.
#[derive(Clone, Debug, PartialEq)]
pub enum Verdict {
    /// The numeric criterion holds.
    Pass,
    /// It does not.
    Fail,
    /// The case asks only for the number.
    ReportOnly,
    /// The criterion could not be evaluated (unrecognised text, missing run, engine error).
    NotEvaluated(String),
}

impl std::fmt::Display for Verdict {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Verdict::Pass => f.write_str("pass"),
            Verdict::Fail => f.write_str("FAIL"),
            Verdict::ReportOnly => f.write_str("report only"),
            Verdict::NotEvaluated(why) => write!(f, "not evaluated ({why})"),
        }
    }
}

/// A case's check, evaluated.
#[derive(Clone, Debug)]
pub struct CheckOutcome {
    /// Case identifier.
    pub case_id: String,
    /// What was computed for the check, with units.
    pub computed: String,
    /// What the dissertation reports.
    pub reported: String,
    /// The verdict.
    pub verdict: Verdict,
    /// The check text from the file.
    pub check: String,
}

/// Formats a reported value: numbers as they are, `[a, b]` as a range.
pub(super) fn format_reported_value(v: &Value) -> String {
    match v {
        Value::Array(a) if a.len() == 2 && a.iter().all(Value::is_number) => format!("{}–{}", a[0], a[1]),
        Value::String(s) => s.clone(),
        other => other.to_string(),
    }
}

pub(super) fn format_reported(v: Option<&Value>) -> String {
    match v {
        Some(Value::Object(m)) => {
            m.iter().map(|(k, x)| format!("{k}: {}", format_reported_value(x))).collect::<Vec<_>>().join("; ")
        }
        Some(other) => format_reported_value(other),
        None => "-".to_string(),
    }
}

/// Stopping distance of a run, or why there is none.
pub(super) fn distance_m(run: &Run) -> Result<f64, StudyError> {
    match &run.outcome {
        Ok(p) => p.stopping_distance_m.ok_or_else(|| StudyError::Check(format!("{} did not stop", run.role))),
        Err(e) => Err(e.clone().within(&run.role)),
    }
}

pub(super) fn prediction(run: &Run) -> Result<&Prediction, StudyError> {
    run.outcome.as_ref().map_err(|e| e.clone().within(&run.role))
}

pub(super) fn find_role<'a>(runs: &'a [Run], role: &str) -> Result<&'a Run, StudyError> {
    runs.iter().find(|r| r.role == role).ok_or_else(|| StudyError::Check(format!("the case has no {role}")))
}

pub(super) fn verdict(ok: bool) -> Verdict {
    if ok {
        Verdict::Pass
    } else {
        Verdict::Fail
    }
}

/// Evaluates a check on a case's runs: the computed text and the verdict.
pub(super) fn evaluate(check: &Check, runs: &[Run]) -> Result<(String, Verdict), StudyError> {
    let first = runs.first().ok_or("the case has no requests")?;
    match check {
        Check::WithinPercent { quantity, percent, target } => {
            let p = prediction(first)?;
            let json = serde_json::to_value(p).map_err(StudyError::json("the prediction as JSON"))?;
            let value = json
                .get(quantity)
                .and_then(Value::as_f64)
                .ok_or_else(|| format!("{quantity} is not a number in the prediction"))?;
            let deviation_percent = 100.0 * (value - target) / target;
            let ok = deviation_percent.abs() <= *percent;
            Ok((format!("{quantity} = {value:.1} ({deviation_percent:+.1} % from {target})"), verdict(ok)))
        }
        Check::CompareLongerBy { min_m, max_m } => {
            let d_request = distance_m(find_role(runs, "request")?)?;
            let d_compare = distance_m(find_role(runs, "compare_with")?)?;
            let diff_m = d_compare - d_request;
            let ok = (*min_m..=*max_m).contains(&diff_m);
            Ok((
                format!("d(compare_with) − d(request) = {d_compare:.2} − {d_request:.2} = {diff_m:+.2} m"),
                verdict(ok),
            ))
        }
        Check::AbsDifferenceAtMost { max_m } => {
            let d_request = distance_m(find_role(runs, "request")?)?;
            let d_compare = distance_m(find_role(runs, "compare_with")?)?;
            let diff_m = d_request - d_compare;
            Ok((
                format!("d(request) − d(compare_with) = {d_request:.2} − {d_compare:.2} = {diff_m:+.2} m"),
                verdict(diff_m.abs() <= *max_m),
            ))
        }
        Check::NoLockupDistancesFall => {
            // Order by notch as the requests give it (1, 2, 3); the labels say which is which.
            let mut d = Vec::new();
            let mut lockups = Vec::new();
            for r in runs {
                d.push(distance_m(r)?);
                lockups.push(prediction(r)?.wheel_lockup);
            }
            let falls = d.windows(2).all(|w| w[1] < w[0]);
            let no_lockup = lockups.iter().all(|l| !l);
            let ds = d.iter().map(|x| format!("{x:.1}")).collect::<Vec<_>>().join(", ");
            let ls = lockups.iter().map(|&l| yes_no(l)).collect::<Vec<_>>().join(", ");
            Ok((format!("d = {ds} m; lock-up {ls}"), verdict(falls && no_lockup)))
        }
        Check::DistanceGapsGrow => {
            let mut by_speed = Vec::new();
            for r in runs {
                by_speed.push((prediction(r)?.initial_speed_kmh, distance_m(r)?));
            }
            by_speed.sort_by(|a, b| a.0.total_cmp(&b.0));
            let [(v_lo, d_lo), (v_mid, d_mid), (v_hi, d_hi)] = by_speed[..] else {
                return Err(StudyError::Check(format!("needs three runs, got {}", by_speed.len())));
            };
            let (gap_hi, gap_lo) = (d_hi - d_mid, d_mid - d_lo);
            Ok((
                format!(
                    "d({v_hi})−d({v_mid}) = {d_hi:.1}−{d_mid:.1} = {gap_hi:.1} m; d({v_mid})−d({v_lo}) = {d_mid:.1}−{d_lo:.1} = {gap_lo:.1} m"
                ),
                verdict(gap_hi > gap_lo),
            ))
        }
        Check::SlidesAbove { min_creep } => {
            let p = prediction(first)?;
            let ok = p.max_normalized_creep >= *min_creep && p.wheel_lockup;
            Ok((
                format!(
                    "max_normalized_creep = {:.3}, wheel_lockup {}, max creepage {:.4}",
                    p.max_normalized_creep, p.wheel_lockup, p.max_creepage
                ),
                verdict(ok),
            ))
        }
        Check::MeanLocoAxlePeakCreep { target, tolerance } => {
            let p = prediction(first)?;
            let loco = p.peak_normalized_creep_by_axle.first().ok_or("no axles in the prediction")?;
            if loco.len() != 6 {
                return Err(StudyError::Check(format!(
                    "the first vehicle has {} axles, not the locomotive's six",
                    loco.len()
                )));
            }
            let mean = loco.iter().sum::<f64>() / loco.len() as f64;
            let axles = loco.iter().map(|x| format!("{x:.3}")).collect::<Vec<_>>().join(", ");
            let ok = (mean - target).abs() <= *tolerance && !p.wheel_lockup;
            Ok((format!("axle peaks {axles}; mean {mean:.3}; lock-up {}", yes_no(p.wheel_lockup)), verdict(ok)))
        }
        Check::NoLockup => {
            let p = prediction(first)?;
            Ok((
                format!(
                    "lock-up {} (max creepage {:.4}, {:.3} s at the adhesion limit)",
                    yes_no(p.wheel_lockup),
                    p.max_creepage,
                    p.adhesion_limit_time_s
                ),
                verdict(!p.wheel_lockup),
            ))
        }
        Check::CouplersBelow { max_kn } => {
            let p = prediction(first)?;
            Ok((
                format!("max coupler force {:.1} kN", p.max_coupler_force_kn),
                verdict(p.max_coupler_force_kn < *max_kn),
            ))
        }
        Check::TrackingRmsBelow { max_rms } => {
            let p = prediction(first)?;
            let c = p.controller.as_ref().ok_or("the run has no closed-loop controller report")?;
            let rms =
                c.tracking_rms.ok_or("the command was saturated all the time after 10 s: no tracking to judge")?;
            let worst = c.worst_tracking_rms.unwrap_or(rms);
            Ok((
                format!(
                    "tracking RMS {rms:.4} (worst axle {worst:.4}; command saturated {:.1} s after 10 s)",
                    c.saturated_time_s
                ),
                verdict(rms < *max_rms),
            ))
        }
        Check::All(clauses) => {
            let mut computed = Vec::new();
            let mut overall = Verdict::Pass;
            for clause in clauses {
                let (text, v) = evaluate(clause, runs)?;
                computed.push(text);
                overall = match (overall, v) {
                    (Verdict::NotEvaluated(why), _) | (_, Verdict::NotEvaluated(why)) => Verdict::NotEvaluated(why),
                    (Verdict::Fail, _) | (_, Verdict::Fail) => Verdict::Fail,
                    (Verdict::ReportOnly, _) | (_, Verdict::ReportOnly) => Verdict::ReportOnly,
                    (Verdict::Pass, Verdict::Pass) => Verdict::Pass,
                };
            }
            Ok((computed.join("; "), overall))
        }
        Check::SameAs { case_id } => {
            Err(StudyError::Check(format!("refers to {case_id}, which the file does not resolve")))
        }
        Check::ReportOnly => {
            let d = distance_m(first)?;
            Ok((format!("stopping_distance_m = {d:.1}"), Verdict::ReportOnly))
        }
        Check::Unrecognised => Ok((
            distance_m(first).map(|d| format!("stopping_distance_m = {d:.1}")).unwrap_or_default(),
            Verdict::NotEvaluated("check text not recognised".into()),
        )),
    }
}

/// The check of a case, with `as OTHER` replaced (once) by the other case's check.
pub(super) fn resolved_check(case: &Case, all: &[Case]) -> Check {
    let check = cases::parse_check(case.check.as_deref().unwrap_or_default());
    if let Check::SameAs { case_id } = &check {
        if let Some(text) = all.iter().find(|c| c.id == *case_id).and_then(|c| c.check.as_deref()) {
            // A reference to a reference is not followed: it stays unresolved.
            return cases::parse_check(text);
        }
    }
    check
}

/// A case's check evaluated on its runs, with what the dissertation reports.
pub fn check_case(case: &Case, all: &[Case], runs: &[Run]) -> CheckOutcome {
    let text = case.check.clone().unwrap_or_default();
    let (computed, verdict) = match evaluate(&resolved_check(case, all), runs) {
        Ok(x) => x,
        Err(why) => (String::new(), Verdict::NotEvaluated(why.to_string())),
    };
    CheckOutcome {
        case_id: case.id.clone(),
        computed,
        reported: format_reported(case.reported.as_ref()),
        verdict,
        check: text,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::json;

    #[test]
    fn reported_ranges_read_as_ranges() {
        assert_eq!(format_reported(Some(&json!({"stopping_distance_m": [489, 493]}))), "stopping_distance_m: 489–493");
        assert_eq!(format_reported(None), "-");
    }
}
