//! Property fuzzing of the request parser and validator: adversarial JSON straight into
//! `PredictRequest::from_json` and `into_scenario_with`. Nothing may panic; JSON that parses
//! and is then refused must be refused with a `RequestError` naming a field of the request.
//! No simulation runs, so this is fast.
#![forbid(unsafe_code)]

use proptest::prelude::*;
use ptc_brake::api::request::Limits;
use ptc_brake::api::PredictRequest;
use serde_json::{json, Map, Value};

/// Top-level fields a `RequestError::field` may start with.
const TOP: [&str; 7] = ["consist", "initial_speed_kmh", "adhesion", "braking", "track", "model", "output"];

fn limits() -> Limits {
    Limits::default()
}

/// Parses and validates `text`; panics (failing the property) only on a rejection that does not
/// name a field. Returns whether the request was accepted.
fn check_text(text: &str) -> bool {
    let req = match PredictRequest::from_json(text) {
        // A typed serde error: syntax, wrong type, unknown field, out-of-range number.
        Err(e) => {
            assert!(!e.to_string().is_empty());
            return false;
        }
        Ok(r) => r,
    };
    match req.into_scenario_with(&limits()) {
        Ok(_) => true,
        Err(e) => {
            let head = e.field.split(['.', '[']).next().unwrap_or_default();
            assert!(TOP.contains(&head), "rejection names no request field: {e:?}\nrequest: {text}");
            assert!(!e.message.is_empty(), "rejection without a message: {e:?}");
            assert!(e.to_string().starts_with(&e.field), "display does not lead with the field: {e}");
            false
        }
    }
}

fn check(v: &Value) -> bool {
    check_text(&v.to_string())
}

/// A valid request to mutate.
fn base() -> Value {
    json!({"consist":[{"preset":"locomotive_sd90mac","count":1},{"preset":"wagon_loaded","count":2}],
           "initial_speed_kmh":54,"adhesion":{"constant":0.4},
           "braking":{"motor":"dc","control":{"notch":2},"application_delay_s":1,"application_ramp_s":4},
           "track":{"gradient_permille":[[0,0],[1000,5]],"curves":[{"from_m":0,"to_m":100,"radius_m":500}]},
           "model":{"fidelity":"full","resistance":"seed","rtol":1e-6,"max_distance_m":30000,"max_time_s":1800},
           "output":{"trace":false,"trace_interval_s":0.5}})
}

/// Adversarial scalars and small structures.
fn nasty() -> impl Strategy<Value = Value> {
    let scalars = prop_oneof![
        Just(json!("NaN")),
        Just(json!("nan")),
        Just(json!("Infinity")),
        Just(json!("-Infinity")),
        Just(json!("inf")),
        Just(json!("1e400")),
        Just(json!("")),
        Just(json!(null)),
        Just(json!(true)),
        Just(json!(0)),
        Just(json!(-0.0)),
        Just(json!(-1)),
        Just(json!(1e308)),
        Just(json!(-1e308)),
        Just(json!(f64::MIN_POSITIVE)),
        Just(json!(5e-324)),
        Just(json!(u64::MAX)),
        Just(json!(i64::MIN)),
        Just(json!(4_294_967_296u64)),
        Just(json!(1_000_000)),
        Just(json!([])),
        Just(json!({})),
        Just(json!([[]])),
        any::<f64>().prop_map(|x| serde_json::Number::from_f64(x).map(Value::Number).unwrap_or(Value::Null)),
        any::<i64>().prop_map(|x| json!(x)),
        "[a-z_]{0,12}".prop_map(Value::String),
    ];
    scalars.prop_recursive(3, 16, 4, |inner| {
        prop_oneof![
            prop::collection::vec(inner.clone(), 0..4).prop_map(Value::Array),
            prop::collection::btree_map("[a-z_]{1,10}", inner, 0..4)
                .prop_map(|m| Value::Object(m.into_iter().collect::<Map<_, _>>())),
        ]
    })
}

/// Every path (as keys and indices) to a value inside `v`.
fn paths(v: &Value, here: &mut Vec<Step>, out: &mut Vec<Vec<Step>>) {
    out.push(here.clone());
    match v {
        Value::Object(m) => {
            for (k, c) in m {
                here.push(Step::Key(k.clone()));
                paths(c, here, out);
                here.pop();
            }
        }
        Value::Array(a) => {
            for (i, c) in a.iter().enumerate() {
                here.push(Step::Index(i));
                paths(c, here, out);
                here.pop();
            }
        }
        _ => {}
    }
}

#[derive(Clone, Debug)]
enum Step {
    Key(String),
    Index(usize),
}

fn at<'a>(v: &'a mut Value, path: &[Step]) -> Option<&'a mut Value> {
    let mut cur = v;
    for s in path {
        cur = match s {
            Step::Key(k) => cur.get_mut(k.as_str())?,
            Step::Index(i) => cur.get_mut(*i)?,
        };
    }
    Some(cur)
}

/// Table rows: finite, adversarial or unsorted, possibly empty.
fn rows() -> impl Strategy<Value = Value> {
    let x = prop_oneof![-1e6..1e6f64, Just(0.0), Just(1e308), Just(-1e308), Just(f64::MIN_POSITIVE), (0.0..1.0f64),];
    prop::collection::vec((x.clone(), x), 0..12)
        .prop_map(|r| Value::Array(r.into_iter().map(|(a, b)| json!([a, b])).collect()))
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 2048, failure_persistence: None, .. ProptestConfig::default() })]

    /// Any field of a valid request replaced by an adversarial value.
    #[test]
    fn one_field_replaced(pick in any::<prop::sample::Index>(), value in nasty()) {
        let mut v = base();
        let mut all = Vec::new();
        paths(&v, &mut Vec::new(), &mut all);
        let path = pick.get(&all).clone();
        if let Some(slot) = at(&mut v, &path) {
            *slot = value;
        }
        check(&v);
    }

    /// An adversarial key-value pair added to any object of a valid request.
    #[test]
    fn field_added(pick in any::<prop::sample::Index>(), key in "[a-z_]{1,24}", value in nasty()) {
        let mut v = base();
        let mut all = Vec::new();
        paths(&v, &mut Vec::new(), &mut all);
        let path = pick.get(&all).clone();
        if let Some(Value::Object(m)) = at(&mut v, &path) {
            m.insert(key, value);
        }
        check(&v);
    }

    /// Consist counts from 0 to beyond u32, in several entries; preset and vehicle mixed.
    #[test]
    fn consist_counts(counts in prop::collection::vec(prop_oneof![0u64..5, Just(400), Just(401),
                            Just(10_000), Just(1_000_000), Just(u32::MAX as u64), Just(u32::MAX as u64 + 1)], 0..5),
                      vehicle in any::<bool>()) {
        let mut v = base();
        let entries: Vec<Value> = counts.iter().enumerate().map(|(i, c)| {
            if vehicle && i % 2 == 1 {
                json!({"vehicle": {"kind": "wagon", "carbody_mass_kg": 80000}, "count": c})
            } else {
                json!({"preset": if i == 0 { "locomotive_sd90mac" } else { "wagon_empty" }, "count": c})
            }
        }).collect();
        v["consist"] = Value::Array(entries);
        let total: u64 = counts.iter().sum();
        let ok = check(&v);
        if ok {
            prop_assert!((1..=400).contains(&total), "accepted {total} vehicles");
        }
    }

    /// Adhesion, gradient and curve tables: empty, unsorted, duplicated, extreme.
    #[test]
    fn tables(r in rows(), which in 0usize..5) {
        let mut v = base();
        match which {
            0 => v["adhesion"] = json!({"by_time_s": r}),
            1 => v["adhesion"] = json!({"by_distance_m": r, "interpolation": "step"}),
            2 => v["adhesion"] = json!({"by_speed_kmh": r}),
            3 => v["track"]["gradient_permille"] = r,
            _ => {
                let curves: Vec<Value> = r.as_array().into_iter().flatten()
                    .map(|row| json!({"from_m": row[0], "to_m": row[1], "radius_m": row[1]})).collect();
                v["track"]["curves"] = Value::Array(curves);
            }
        }
        check(&v);
    }

    /// Arbitrary bytes as text, and arbitrary JSON values, as a whole request.
    #[test]
    fn arbitrary_text(s in ".{0,200}") {
        check_text(&s);
    }

    #[test]
    fn arbitrary_value(v in nasty()) {
        check(&v);
    }
}

/// Deep nesting must be refused by the parser's recursion limit, not overflow the stack.
#[test]
fn deep_nesting() {
    for depth in [200usize, 10_000, 100_000] {
        let arrays = format!("{}{}", "[".repeat(depth), "]".repeat(depth));
        assert!(!check_text(&arrays));
        let mut v = base();
        v["model"] = Value::Null;
        let text = v.to_string().replace("\"model\":null", &format!("\"model\":{arrays}"));
        assert!(!check_text(&text));
        let objects = format!("{}1{}", "{\"a\":".repeat(depth), "}".repeat(depth));
        assert!(!check_text(&objects));
    }
}

/// Numbers the JSON grammar allows but f64 cannot hold, and NaN spellings, per numeric field.
#[test]
fn numbers_out_of_range() {
    for field in ["initial_speed_kmh", "adhesion.constant", "model.rtol", "model.max_distance_m"] {
        for bad in ["1e400", "-1e400", "\"NaN\"", "\"Infinity\"", "NaN", "Infinity", "1e-400", "0", "-0", "1e308"] {
            let mut v = base();
            let mut slot = &mut v;
            for k in field.split('.') {
                slot = &mut slot[k];
            }
            *slot = json!("__X__");
            let text = v.to_string().replace("\"__X__\"", bad);
            assert!(!check_text(&text), "{field} = {bad} accepted");
        }
    }
}

/// A table at the row limit and one row beyond.
#[test]
fn table_row_limit() {
    let n = limits().max_table_rows;
    for rows in [n, n + 1] {
        let table: Vec<Value> = (0..rows).map(|i| json!([i as f64, 0.3])).collect();
        let mut v = base();
        v["adhesion"] = json!({"by_distance_m": table});
        let ok = check(&v);
        assert_eq!(ok, rows <= n, "{rows} rows");
    }
}

/// The base request is valid (so mutations start from an accepted request).
#[test]
fn base_is_valid() {
    assert!(check(&base()));
}
