//! Running the requests of a case: as given, or with a trace for the figures.

use super::cases::Case;
use super::error::StudyError;
use crate::api::request::OutputSpec;
use crate::api::PredictRequest;
use crate::engine::{predict, Budget, Prediction, Scenario};
use serde_json::Value;
use std::collections::BTreeMap;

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
    pub outcome: Result<Prediction, StudyError>,
    /// The prediction with a trace, at [`TRACE_RTOL`], for traces and figures.
    pub traced: Result<Prediction, StudyError>,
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
pub enum Mode {
    /// Exactly as given.
    AsGiven,
    /// With a [`TRACE_INTERVAL_S`] trace at [`TRACE_RTOL`] (chapter 4, see the module notes).
    TracedTight,
    /// With a [`TRACE_INTERVAL_S`] trace at the request's own tolerance. Each sample is a solver
    /// step from the last accepted state, as accurate as the steps, so it needs no tighter
    /// tolerance (chapter 5).
    Traced,
}

/// One request's scenario in the given mode.
pub fn scenario(request: &Value, mode: Mode) -> Result<Scenario, StudyError> {
    let mut req: PredictRequest =
        serde_json::from_value(request.clone()).map_err(StudyError::json("malformed request"))?;
    if mode != Mode::AsGiven {
        req.output = Some(OutputSpec { trace: Some(true), trace_interval_s: Some(TRACE_INTERVAL_S) });
    }
    if mode == Mode::TracedTight {
        req.model.get_or_insert_with(Default::default).rtol = Some(TRACE_RTOL);
    }
    req.into_scenario().map_err(StudyError::Invalid)
}

/// Runs one request in the given mode.
pub fn run_request(request: &Value, mode: Mode) -> Result<Prediction, StudyError> {
    predict(&scenario(request, mode)?, &Budget::unlimited()).map_err(StudyError::Engine)
}

/// Every request of a case, as given and traced (chapter 4 at [`TRACE_RTOL`]).
pub fn run_case(case: &Case) -> Vec<Run> {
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
}
