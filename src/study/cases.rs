//! The seed validation file (`seed-cases.json`) and its `check` texts.
//!
//! Requests are kept as JSON values until they are run, so that each one goes through
//! [`crate::api::PredictRequest`] exactly as a client request would (unknown fields rejected).
//! The `check` texts are prose; [`parse_check`] recognises the forms the chapter-4 and
//! chapter-5 cases use and leaves anything else as [`Check::Unrecognised`], which is reported, never guessed at.

use super::error::StudyError;
use serde::Deserialize;
use serde_json::Value;
use std::path::Path;

/// The parts of the cases file the study reads; other top-level keys are ignored.
#[derive(Clone, Debug, Deserialize)]
pub struct CasesFile {
    /// Every case, in file order.
    pub cases: Vec<Case>,
}

/// One validation case.
#[derive(Clone, Debug, Deserialize)]
pub struct Case {
    /// Identifier, e.g. `ch4.5.1-loaded`.
    pub id: String,
    /// Dissertation section.
    #[serde(default)]
    pub section: Option<String>,
    /// A single request.
    #[serde(default)]
    pub request: Option<Value>,
    /// Several requests compared with each other.
    #[serde(default)]
    pub requests: Option<Vec<Value>>,
    /// A second request the first is compared with.
    #[serde(default)]
    pub compare_with: Option<Value>,
    /// What the dissertation reports.
    #[serde(default)]
    pub reported: Option<Value>,
    /// The acceptance criterion, as prose.
    #[serde(default)]
    pub check: Option<String>,
    /// Calibration, validation, open discrepancy...
    #[serde(default)]
    pub role: Option<String>,
}

impl Case {
    /// Whether the case belongs to chapter 4 (fixed-notch control).
    pub fn is_chapter_4(&self) -> bool {
        self.id.starts_with("ch4")
    }

    /// Whether the case belongs to chapter 5 (MRAC on the dynamic brakes).
    pub fn is_chapter_5(&self) -> bool {
        self.id.starts_with("ch5")
    }

    /// The runs of the case, in order, each with a short role name: `request`, then
    /// `compare_with`, then `requests[i]`.
    pub fn runs(&self) -> Vec<(String, Value)> {
        let mut out = Vec::new();
        if let Some(r) = &self.request {
            out.push(("request".to_string(), r.clone()));
        }
        if let Some(r) = &self.compare_with {
            out.push(("compare_with".to_string(), r.clone()));
        }
        if let Some(rs) = &self.requests {
            for (i, r) in rs.iter().enumerate() {
                out.push((format!("requests[{i}]"), r.clone()));
            }
        }
        out
    }
}

/// Reads and parses a cases file.
pub fn load(path: &Path) -> Result<CasesFile, StudyError> {
    let text = std::fs::read_to_string(path).map_err(StudyError::io("reading", path))?;
    serde_json::from_str(&text).map_err(StudyError::json(format!("parsing {}", path.display())))
}

/// An acceptance criterion the study can evaluate.
#[derive(Clone, Debug, PartialEq)]
pub enum Check {
    /// `QUANTITY within PCT% of TARGET`, on the first run.
    WithinPercent {
        /// Prediction field, e.g. `stopping_distance_m`.
        quantity: String,
        /// Tolerance (%).
        percent: f64,
        /// Target value.
        target: f64,
    },
    /// `... longer by LO to HI m`: the `compare_with` run stops longer than the request run
    /// by an amount in [LO, HI] (m). The case file names the "without" variant second.
    CompareLongerBy {
        /// Least difference (m).
        min_m: f64,
        /// Greatest difference (m).
        max_m: f64,
    },
    /// `|difference| at most X m`, difference = request − compare_with (m).
    AbsDifferenceAtMost {
        /// Bound (m).
        max_m: f64,
    },
    /// `no lock-up in any notch; distances fall as the notch rises`.
    NoLockupDistancesFall,
    /// `d(90) - d(72) > d(72) - d(54)`: three runs in rising speed, distance convex in speed.
    DistanceGapsGrow,
    /// `max_normalized_creep >= X and wheel_lockup true`.
    SlidesAbove {
        /// Least max normalized creep (-).
        min_creep: f64,
    },
    /// `mean over the locomotive's six axles of each axle's peak normalized creep is within
    /// TOL of TARGET, no lock-up`.
    MeanLocoAxlePeakCreep {
        /// Target mean (-).
        target: f64,
        /// Tolerance (-).
        tolerance: f64,
    },
    /// `no wheel lock-up` / `no lock-up`, as one clause of a compound check.
    NoLockup,
    /// `couplers below X kN`: the largest coupler force magnitude is below X.
    CouplersBelow {
        /// Bound (kN).
        max_kn: f64,
    },
    /// `... y_p tracks y_m with RMS error below X` / `the RMS of y_p - y_m ... is below X`:
    /// the engine's `controller.tracking_rms` (first controller, after t = 10 s, command not
    /// saturated, the same definition as the check's) is below X.
    TrackingRmsBelow {
        /// Bound on the RMS of y_p − y_m (-).
        max_rms: f64,
    },
    /// Clauses separated by `;`, every one of which must hold.
    All(Vec<Check>),
    /// `as CASE`: the check of another case of the file.
    SameAs {
        /// The other case's identifier.
        case_id: String,
    },
    /// `report only: ...`: nothing to pass or fail.
    ReportOnly,
    /// A check text the study does not know how to evaluate.
    Unrecognised,
}

/// The numbers in a text, in order (signs and decimals kept; `%` and units dropped).
fn numbers(text: &str) -> Vec<f64> {
    let mut out = Vec::new();
    let mut cur = String::new();
    let flush = |cur: &mut String, out: &mut Vec<f64>| {
        // A lone "." or "-" (end of sentence, dash) is not a number.
        if let Ok(v) = cur.trim_end_matches('.').parse::<f64>() {
            out.push(v);
        }
        cur.clear();
    };
    for c in text.chars() {
        let starts_number = c == '-' && cur.is_empty();
        if c.is_ascii_digit() || (c == '.' && !cur.is_empty()) || starts_number {
            cur.push(c);
        } else {
            flush(&mut cur, &mut out);
        }
    }
    flush(&mut cur, &mut out);
    out
}

/// The numbers following the first occurrence of `marker` in `text`.
fn numbers_after(text: &str, marker: &str) -> Option<Vec<f64>> {
    text.find(marker).map(|i| numbers(&text[i + marker.len()..]))
}

/// The first number after `marker` in `text`.
fn first_number_after(text: &str, marker: &str) -> Option<f64> {
    numbers_after(text, marker).and_then(|n| n.first().copied())
}

/// One clause of a compound (`;`-separated) check, in lower case.
fn parse_clause(clause: &str) -> Check {
    let c = clause.trim();
    if c == "no wheel lock-up" || c == "no lock-up" || c.starts_with("no wheel lock-up (") {
        return Check::NoLockup;
    }
    if c.starts_with("couplers below") && c.contains("kn") {
        return first_number_after(c, "couplers below")
            .map_or(Check::Unrecognised, |max_kn| Check::CouplersBelow { max_kn });
    }
    let names_tracking = c.contains("y_p") && c.contains("y_m") && c.contains("rms");
    if names_tracking {
        // "... with RMS error below 0.15. An independent ..." or "... is below 0.15": the
        // first number after "below" is the bound (the `t = 10 s` before it is part of the
        // definition the engine's tracking RMS uses).
        return first_number_after(c, "below")
            .map_or(Check::Unrecognised, |max_rms| Check::TrackingRmsBelow { max_rms });
    }
    parse_within_percent(c)
}

/// `QUANTITY within PCT% of TARGET`, QUANTITY a bare field name.
fn parse_within_percent(lower: &str) -> Check {
    if let Some(i) = lower.find(" within ") {
        let quantity = lower[..i].trim();
        let is_field = !quantity.is_empty() && quantity.chars().all(|c| c.is_ascii_alphanumeric() || c == '_');
        if let (true, Some(n)) = (is_field, numbers_after(lower, " within ")) {
            if let ([percent, target, ..], true) = (&n[..], lower.contains('%')) {
                return Check::WithinPercent { quantity: quantity.to_string(), percent: *percent, target: *target };
            }
        }
    }
    Check::Unrecognised
}

/// Recognises the check forms of the chapter-4 and chapter-5 cases. Matching is on the
/// distinctive phrase of each form, then the numbers after it, so trailing commentary is
/// ignored. A text of `;`-separated clauses is [`Check::All`] when every clause is recognised.
pub fn parse_check(text: &str) -> Check {
    let t = text.trim();
    let lower = t.to_ascii_lowercase();
    if lower.starts_with("report only") {
        return Check::ReportOnly;
    }
    if lower.contains("mean over the locomotive") && lower.contains("peak normalized creep") {
        if let Some(n) = numbers_after(&lower, "within") {
            if let [tolerance, target, ..] = n[..] {
                return Check::MeanLocoAxlePeakCreep { target, tolerance };
            }
        }
        return Check::Unrecognised;
    }
    if lower.starts_with("max_normalized_creep >=") && lower.contains("wheel_lockup true") {
        if let Some(&min_creep) = numbers_after(&lower, ">=").as_ref().and_then(|n| n.first()) {
            return Check::SlidesAbove { min_creep };
        }
        return Check::Unrecognised;
    }
    if lower.contains("distances fall as the notch rises") && lower.contains("no lock-up") {
        return Check::NoLockupDistancesFall;
    }
    if lower.replace(' ', "").starts_with("d(90)-d(72)>d(72)-d(54)") {
        return Check::DistanceGapsGrow;
    }
    if lower.starts_with("|difference| at most") {
        if let Some(&max_m) = numbers_after(&lower, "at most").as_ref().and_then(|n| n.first()) {
            return Check::AbsDifferenceAtMost { max_m };
        }
        return Check::Unrecognised;
    }
    if let Some(n) = numbers_after(&lower, "longer by") {
        if let [min_m, max_m, ..] = n[..] {
            // "0.5 to 5": the parser reads "to" as a separator, so both bounds arrive.
            return Check::CompareLongerBy { min_m, max_m };
        }
        return Check::Unrecognised;
    }
    if let Some(case_id) = lower.strip_prefix("as ") {
        let case_id = case_id.trim();
        // The identifier is the whole rest, in the file's spelling (ids are lower case).
        if !case_id.is_empty() && !case_id.contains(char::is_whitespace) {
            return Check::SameAs { case_id: case_id.to_string() };
        }
        return Check::Unrecognised;
    }
    if lower.contains(';') {
        let clauses: Vec<Check> = lower.split(';').map(parse_clause).collect();
        if clauses.contains(&Check::Unrecognised) {
            return Check::Unrecognised;
        }
        return Check::All(clauses);
    }
    parse_within_percent(&lower)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn numbers_reads_decimals_and_ranges() {
        assert_eq!(numbers("within 3% of 491"), vec![3.0, 491.0]);
        assert_eq!(numbers("longer by 0.5 to 5 m."), vec![0.5, 5.0]);
        assert_eq!(numbers("at most 3 m (+2.0 m, about 1 %)"), vec![3.0, 2.0, 1.0]);
    }

    #[test]
    fn parses_every_chapter_4_form() {
        assert_eq!(
            parse_check("stopping_distance_m within 3% of 491"),
            Check::WithinPercent { quantity: "stopping_distance_m".into(), percent: 3.0, target: 491.0 }
        );
        assert_eq!(
            parse_check("without drag the stop is longer by 0.5 to 5 m"),
            Check::CompareLongerBy { min_m: 0.5, max_m: 5.0 }
        );
        assert_eq!(
            parse_check("|difference| at most 3 m (the seed reports +2.0 m, about 1 %, slack longer); the speed"),
            Check::AbsDifferenceAtMost { max_m: 3.0 }
        );
        assert_eq!(
            parse_check("no lock-up in any notch; distances fall as the notch rises"),
            Check::NoLockupDistancesFall
        );
        assert_eq!(parse_check("d(90) - d(72) > d(72) - d(54)"), Check::DistanceGapsGrow);
        assert_eq!(
            parse_check("max_normalized_creep >= 0.95 and wheel_lockup true: notch 3 needs more adhesion"),
            Check::SlidesAbove { min_creep: 0.95 }
        );
        assert_eq!(
            parse_check(
                "the mean over the locomotive's six axles of each axle's peak normalized creep is within 0.05 \
                 of 0.78, no lock-up. Weight transfer spreads the axles: about 0.70 on the first"
            ),
            Check::MeanLocoAxlePeakCreep { target: 0.78, tolerance: 0.05 }
        );
        assert_eq!(parse_check("report only: a rigid-train calculation gives about 165 m"), Check::ReportOnly);
    }

    #[test]
    fn parses_the_chapter_5_compound_checks() {
        let distance = "stopping_distance_m within 10% of 1371; no wheel lock-up (spec/api.md definition); couplers \
             below 1100 kN; over the stretches after t = 10 s where the command is not saturated, the controlled \
             axle's y_p tracks y_m with RMS error below 0.15. An independent implementation of the specified \
             controller (ideal measurement of y_p) stops in about 1315 m (DC) and 1320 m (AC), with RMS 0.07";
        assert_eq!(
            parse_check(distance),
            Check::All(vec![
                Check::WithinPercent { quantity: "stopping_distance_m".into(), percent: 10.0, target: 1371.0 },
                Check::NoLockup,
                Check::CouplersBelow { max_kn: 1100.0 },
                Check::TrackingRmsBelow { max_rms: 0.15 },
            ])
        );
        let time = "no wheel lock-up; after t = 10 s, where the command is not saturated, the RMS of y_p - y_m on \
             the controlled axle is below 0.15; couplers below 1100 kN";
        assert_eq!(
            parse_check(time),
            Check::All(vec![
                Check::NoLockup,
                Check::TrackingRmsBelow { max_rms: 0.15 },
                Check::CouplersBelow { max_kn: 1100.0 }
            ])
        );
        assert_eq!(parse_check("as ch5.4.1-dc"), Check::SameAs { case_id: "ch5.4.1-dc".into() });
    }

    #[test]
    fn a_compound_with_an_unknown_clause_is_not_guessed() {
        assert_eq!(parse_check("no wheel lock-up; the driver is happy"), Check::Unrecognised);
        assert_eq!(parse_check("couplers below strong; no lock-up"), Check::Unrecognised);
        assert_eq!(parse_check("as the other one"), Check::Unrecognised);
    }

    #[test]
    fn unknown_prose_is_not_guessed() {
        assert_eq!(parse_check("the train stops nicely"), Check::Unrecognised);
        assert_eq!(parse_check("stopping distance within reason"), Check::Unrecognised);
        assert_eq!(parse_check(""), Check::Unrecognised);
    }
}
