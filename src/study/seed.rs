//! `ptc-brake study seed`: the chapter-4 and chapter-5 cases of the seed validation file, and
//! the control comparison of [`super::compare`].
//!
//! Every `ch4*` and `ch5*` case is run through the public request path (JSON →
//! [`PredictRequest`] → [`crate::engine::Scenario`] → [`predict()`]) exactly as given; the table
//! and the checks use those predictions. The traces and figures come from a second run of the
//! same request with a trace: for chapter 4 at a tighter tolerance ([`TRACE_RTOL`]), kept from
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

use super::cases::{self, Case, Check};
use super::plot::{self, Panel, Series};
use crate::api::request::OutputSpec;
use crate::api::PredictRequest;
use crate::engine::{predict, Budget, Prediction};
use serde_json::Value;
use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// Trace sampling interval (s).
pub const TRACE_INTERVAL_S: f64 = 0.1;

/// Relative tolerance of the trace runs (-). Against the explicit reference (notch 3,
/// μ = 0.4), interpolated first-axle normalized creep is off by up to 0.88 at 1e-6 and by at
/// most 0.003 at 1e-9, for about four times the work of a 1e-6 run.
pub const TRACE_RTOL: f64 = 1e-9;

/// The result of one request of a case.
#[derive(Clone, Debug)]
pub struct Run {
    /// Case identifier.
    pub case_id: String,
    /// `request`, `compare_with` or `requests[i]`.
    pub role: String,
    /// What distinguishes this run from the others of its case (`-` for a lone run).
    pub varies: String,
    /// The prediction for the request as given, or why there is none.
    pub outcome: Result<Prediction, String>,
    /// The prediction with a trace, at [`TRACE_RTOL`], for traces and figures.
    pub traced: Result<Prediction, String>,
}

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

/// Default location of the cases file, relative to the working directory: the shared copy
/// if present (it is the one the other work streams validate against), else the project's.
fn default_cases_path() -> PathBuf {
    let shared = PathBuf::from("../shared/validation/seed-cases.json");
    if shared.exists() {
        shared
    } else {
        PathBuf::from("tests/data/seed-cases.json")
    }
}

/// Flattens a JSON value into `path → value` leaves (empty objects become a leaf `{}`).
fn flatten(v: &Value, path: String, out: &mut BTreeMap<String, String>) {
    match v {
        Value::Object(m) if !m.is_empty() => {
            for (k, x) in m {
                let p = if path.is_empty() { k.clone() } else { format!("{path}.{k}") };
                flatten(x, p, out);
            }
        }
        Value::Array(a) if !a.is_empty() => {
            for (i, x) in a.iter().enumerate() {
                flatten(x, format!("{path}[{i}]"), out);
            }
        }
        Value::String(s) => {
            out.insert(path, s.clone());
        }
        other => {
            out.insert(path, other.to_string());
        }
    }
}

/// Labels each request by the fields in which the requests of a case differ, e.g.
/// `control.notch=3` or `coupler.slack.slack_m=0.03`.
fn varying_labels(requests: &[&Value]) -> Vec<String> {
    if requests.len() < 2 {
        return vec!["-".to_string(); requests.len()];
    }
    let flat: Vec<BTreeMap<String, String>> = requests
        .iter()
        .map(|r| {
            let mut m = BTreeMap::new();
            flatten(r, String::new(), &mut m);
            m
        })
        .collect();
    let mut keys: Vec<&String> = flat.iter().flat_map(|m| m.keys()).collect();
    keys.sort();
    keys.dedup();
    let differing: Vec<&String> =
        keys.into_iter().filter(|k| flat.iter().any(|m| m.get(*k) != flat[0].get(*k))).collect();
    flat.iter()
        .map(|m| {
            let parts: Vec<String> = differing
                .iter()
                .filter_map(|k| {
                    // `braking.` and `model.` say little in a label; the rest of the path does.
                    let short = k.strip_prefix("braking.").or_else(|| k.strip_prefix("model.")).unwrap_or(k);
                    match m.get(*k).map(String::as_str) {
                        Some("{}") => Some(short.to_string()),
                        Some(v) => Some(format!("{short}={v}")),
                        None => None,
                    }
                })
                .collect();
            if parts.is_empty() {
                "-".to_string()
            } else {
                parts.join(", ")
            }
        })
        .collect()
}

/// How a request is run.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) enum Mode {
    /// Exactly as given.
    AsGiven,
    /// With a [`TRACE_INTERVAL_S`] trace at [`TRACE_RTOL`] (chapter 4, see the module notes).
    TracedTight,
    /// With a [`TRACE_INTERVAL_S`] trace at the request's own tolerance. Each sample is a solver
    /// step from the last accepted state, as accurate as the steps, so it needs no tighter
    /// tolerance (chapter 5).
    Traced,
}

/// Runs one request in the given mode.
pub(super) fn run_request(request: &Value, mode: Mode) -> Result<Prediction, String> {
    let mut req: PredictRequest =
        serde_json::from_value(request.clone()).map_err(|e| format!("malformed request: {e}"))?;
    if mode != Mode::AsGiven {
        req.output = Some(OutputSpec { trace: Some(true), trace_interval_s: Some(TRACE_INTERVAL_S) });
    }
    if mode == Mode::TracedTight {
        req.model.get_or_insert_with(Default::default).rtol = Some(TRACE_RTOL);
    }
    let scenario = req.into_scenario().map_err(|e| format!("invalid request: {e}"))?;
    predict(&scenario, &Budget::unlimited()).map_err(|e| format!("engine: {e}"))
}

fn run_case(case: &Case) -> Vec<Run> {
    let trace_mode = if case.is_chapter_4() { Mode::TracedTight } else { Mode::Traced };
    let runs = case.runs();
    let labels = varying_labels(&runs.iter().map(|(_, r)| r).collect::<Vec<_>>());
    runs.into_iter()
        .zip(labels)
        .map(|((role, request), varies)| Run {
            case_id: case.id.clone(),
            role,
            varies,
            outcome: run_request(&request, Mode::AsGiven),
            traced: run_request(&request, trace_mode),
        })
        .collect()
}

/// Formats a reported value: numbers as they are, `[a, b]` as a range.
fn format_reported_value(v: &Value) -> String {
    match v {
        Value::Array(a) if a.len() == 2 && a.iter().all(Value::is_number) => format!("{}–{}", a[0], a[1]),
        Value::String(s) => s.clone(),
        other => other.to_string(),
    }
}

fn format_reported(v: Option<&Value>) -> String {
    match v {
        Some(Value::Object(m)) => {
            m.iter().map(|(k, x)| format!("{k}: {}", format_reported_value(x))).collect::<Vec<_>>().join("; ")
        }
        Some(other) => format_reported_value(other),
        None => "-".to_string(),
    }
}

pub(super) fn yes_no(b: bool) -> &'static str {
    if b {
        "yes"
    } else {
        "no"
    }
}

/// Stopping distance of a run, or why there is none.
fn distance_m(run: &Run) -> Result<f64, String> {
    match &run.outcome {
        Ok(p) => p.stopping_distance_m.ok_or_else(|| format!("{} did not stop", run.role)),
        Err(e) => Err(format!("{}: {e}", run.role)),
    }
}

fn prediction(run: &Run) -> Result<&Prediction, String> {
    run.outcome.as_ref().map_err(|e| format!("{}: {e}", run.role))
}

fn find_role<'a>(runs: &'a [Run], role: &str) -> Result<&'a Run, String> {
    runs.iter().find(|r| r.role == role).ok_or_else(|| format!("the case has no {role}"))
}

fn verdict(ok: bool) -> Verdict {
    if ok {
        Verdict::Pass
    } else {
        Verdict::Fail
    }
}

/// Evaluates a check on a case's runs: the computed text and the verdict.
fn evaluate(check: &Check, runs: &[Run]) -> Result<(String, Verdict), String> {
    let first = runs.first().ok_or("the case has no requests")?;
    match check {
        Check::WithinPercent { quantity, percent, target } => {
            let p = prediction(first)?;
            let json = serde_json::to_value(p).map_err(|e| e.to_string())?;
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
                return Err(format!("needs three runs, got {}", by_speed.len()));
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
                return Err(format!("the first vehicle has {} axles, not the locomotive's six", loco.len()));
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
        Check::SameAs { case_id } => Err(format!("refers to {case_id}, which the file does not resolve")),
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
fn resolved_check(case: &Case, all: &[Case]) -> Check {
    let check = cases::parse_check(case.check.as_deref().unwrap_or_default());
    if let Check::SameAs { case_id } = &check {
        if let Some(text) = all.iter().find(|c| c.id == *case_id).and_then(|c| c.check.as_deref()) {
            // A reference to a reference is not followed: it stays unresolved.
            return cases::parse_check(text);
        }
    }
    check
}

fn check_case(case: &Case, all: &[Case], runs: &[Run]) -> CheckOutcome {
    let text = case.check.clone().unwrap_or_default();
    let (computed, verdict) = match evaluate(&resolved_check(case, all), runs) {
        Ok(x) => x,
        Err(why) => (String::new(), Verdict::NotEvaluated(why)),
    };
    CheckOutcome {
        case_id: case.id.clone(),
        computed,
        reported: format_reported(case.reported.as_ref()),
        verdict,
        check: text,
    }
}

/// Quotes a CSV field when it needs it.
pub(super) fn csv_field(s: &str) -> String {
    if s.contains([',', '"', '\n']) {
        format!("\"{}\"", s.replace('"', "\"\""))
    } else {
        s.to_string()
    }
}

pub(super) fn opt(v: Option<f64>, decimals: usize) -> String {
    v.map(|x| format!("{x:.decimals$}")).unwrap_or_default()
}

pub(super) fn write_file(path: &Path, text: &str) -> Result<(), String> {
    std::fs::write(path, text).map_err(|e| format!("writing {}: {e}", path.display()))
}

fn summary_csv(runs: &[Run]) -> String {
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
            Err(e) => writeln!(s, "{head},,,,,,,,,,,,,,{}", csv_field(e)),
        };
    }
    s
}

fn checks_csv(checks: &[CheckOutcome]) -> String {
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
pub(super) fn md(s: &str) -> String {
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
                writeln!(s, "| {} | {} | {} | error: {} | | | | | |", md(&r.case_id), md(&r.role), md(&r.varies), md(e))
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
pub(super) fn trace_csv(runs: &[&Run]) -> String {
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

/// What a panel shows.
#[derive(Clone, Copy, Debug)]
pub(super) enum Quantity {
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
pub(super) fn write_figure(
    path: &Path,
    caption: &str,
    selected: &[(&Prediction, &str)],
    panels: &[Quantity],
) -> Result<(), String> {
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

fn write_figures(runs: &[Run], out: &Path) -> Result<Vec<PathBuf>, String> {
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

/// Runs the study, printing a table and writing CSV and SVG files into `out`.
pub fn run(cases_path: Option<&Path>, out: &Path) -> Result<(), String> {
    let path = cases_path.map(Path::to_path_buf).unwrap_or_else(default_cases_path);
    let file = cases::load(&path)?;
    std::fs::create_dir_all(out).map_err(|e| format!("creating {}: {e}", out.display()))?;
    let studied: Vec<&Case> = file.cases.iter().filter(|c| c.is_chapter_4() || c.is_chapter_5()).collect();
    if studied.is_empty() {
        return Err(format!("{} has no chapter-4 or chapter-5 (ch4*, ch5*) cases", path.display()));
    }
    let n_ch5 = studied.iter().filter(|c| c.is_chapter_5()).count();
    eprintln!("study seed: {} chapter-4 and {n_ch5} chapter-5 cases from {}", studied.len() - n_ch5, path.display());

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

    let errors: Vec<String> = runs
        .iter()
        .flat_map(|r| {
            let as_given = r.outcome.as_ref().err().map(|e| format!("{} {}: {e}", r.case_id, r.role));
            let traced = r.traced.as_ref().err().map(|e| format!("{} {} (trace run): {e}", r.case_id, r.role));
            as_given.into_iter().chain(traced)
        })
        .chain(comparison.err())
        .collect();
    if errors.is_empty() {
        Ok(())
    } else {
        Err(format!("{} runs failed: {}", errors.len(), errors.join("; ")))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::json;

    #[test]
    fn labels_name_only_what_differs() {
        let a = json!({"initial_speed_kmh": 54, "model": {"coupler": {"slack": {"slack_m": 0.03}}, "aero_drag": true}});
        let b = json!({"initial_speed_kmh": 54, "model": {"coupler": {"linear": {}}, "aero_drag": true}});
        assert_eq!(varying_labels(&[&a, &b]), vec!["coupler.slack.slack_m=0.03", "coupler.linear"]);
        assert_eq!(varying_labels(&[&a]), vec!["-"]);
    }

    #[test]
    fn reported_ranges_read_as_ranges() {
        assert_eq!(format_reported(Some(&json!({"stopping_distance_m": [489, 493]}))), "stopping_distance_m: 489–493");
        assert_eq!(format_reported(None), "-");
    }

    #[test]
    fn csv_fields_are_quoted_when_needed() {
        assert_eq!(csv_field("a,b"), "\"a,b\"");
        assert_eq!(csv_field("say \"x\""), "\"say \"\"x\"\"\"");
        assert_eq!(csv_field("plain"), "plain");
    }
}
