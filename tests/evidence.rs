//! The air brake against evidence (docs/airbrake.md, "Sources of the defaults" and "Observed
//! stops"): the force-side stand-ins of model m5, stated explicitly, give m5's numbers to the
//! bit; and the nominal answer (the sourced defaults, nothing added) against every published
//! stop or rule found, with the gate: not shorter than the source's figure by more than
//! 15 %. The table this test renders is the one docs/airbrake.md quotes between its `evidence`
//! markers, so the docs cannot drift from the model.

mod common;
use common::*;
use ptc_brake::engine::brakes::pneumatic::{
    Pneumatic, STAND_IN_EMPTY_NBR, STAND_IN_LOADED_NBR, STAND_IN_RIGGING_EFFICIENCY,
};
use serde_json::{json, Value};

const MPH_TO_KMH: f64 = 1.609_344;
const MILE_M: f64 = 1_609.344;
const FT_M: f64 = 0.3048;
/// The gate: the model may be shorter (faster) than a source by at most this share.
const GATE: f64 = 0.15;

/// `locos` ES44AC at the head, `cars` loaded 286k covered hoppers with `brake` on each, no
/// dynamic brake (the figures are the air brake's), locomotives bailed off (the default: the
/// longer stop), μ 0.3 (no car slides), reduced fidelity.
fn train(cars: u32, mph: f64, pneumatic: Value, brake: Value) -> Value {
    json!({
        "consist": [
            {"preset": "locomotive_es44ac", "count": 3},
            {"preset": "covered_hopper_loaded", "count": cars, "brake": brake}
        ],
        "initial_speed_kmh": mph * MPH_TO_KMH,
        "adhesion": {"constant": 0.3},
        "braking": {"dynamic_brake": false, "pneumatic": pneumatic},
        "model": {"fidelity": "reduced"}
    })
}

fn stop(v: &Value) -> (f64, f64) {
    let p = run(&scenario(v));
    assert!(p.stopped, "{:?}", p.not_stopped_reason);
    (p.stopping_distance_m.unwrap_or(f64::NAN), p.stopping_time_s.unwrap_or(f64::NAN))
}

#[test]
fn the_stand_ins_stated_give_model_m5s_numbers_to_the_bit() {
    // Measured with model m5 (commit 98bc5a6's binary, `ptc-brake predict`), printed as the
    // shortest decimals that read back to the same bits; re-measured once the reduced model's
    // locomotives stopped pulling with the dynamic brake off (model/tracking.rs: its smooth
    // minimum with a zero limit dipped below zero), which moved these stops 12 cm shorter.
    let standin = json!({"net_braking_ratio": STAND_IN_LOADED_NBR, "rigging_efficiency": STAND_IN_RIGGING_EFFICIENCY});
    let mut em = train(100, 55.0, json!({"application": "emergency"}), standin.clone());
    // The speed m5 was run at (88.514 km/h, 55 mph to the metre per hour).
    em["initial_speed_kmh"] = json!(88.514);
    assert_eq!(stop(&em), (865.7979295445691, 60.989356958168976), "the issue's train, emergency");
    // Loaded and empty cars together, full service: the empty car's stand-in was 0.25.
    let mut mixed = train(60, 55.0, json!({"application": "full_service"}), standin);
    mixed["initial_speed_kmh"] = json!(88.514);
    mixed["consist"].as_array_mut().unwrap().push(json!({
        "preset": "covered_hopper_empty", "count": 40,
        "brake": {"net_braking_ratio": STAND_IN_EMPTY_NBR, "rigging_efficiency": STAND_IN_RIGGING_EFFICIENCY}
    }));
    assert_eq!(stop(&mixed), (973.7713982358875, 64.98548681575656), "60 loaded + 40 empty, full service");
    // And the sourced defaults do move it: the force side is weaker.
    assert!(stop(&train(100, 55.0, json!({"application": "emergency"}), json!({}))).0 > 1.3 * 865.9);
}

/// One row of the comparison: what the source says and what the model gives, in the source's
/// quantity (a stopping distance or a time; in both the larger is the conservative side).
struct Row {
    case: &'static str,
    source: &'static str,
    figure: f64,
    model: f64,
    unit: &'static str,
}

impl Row {
    /// Model against source, as a share of the source's figure (negative: shorter or faster).
    fn difference(&self) -> f64 {
        self.model / self.figure - 1.0
    }

    fn passes(&self) -> bool {
        self.difference() >= -GATE
    }
}

fn rows() -> Vec<Row> {
    let em = json!({"application": "emergency"});
    let d = |cars, mph, p: &Value| stop(&train(cars, mph, p.clone(), json!({}))).0;
    let mut rows = vec![
        Row {
            case: "100 loaded cars, 55 mph, emergency",
            source: "Operation Lifesaver (90–120 cars): \"a mile or more\"",
            figure: MILE_M,
            model: d(100, 55.0, &em),
            unit: "m",
        },
        Row {
            case: "120 loaded cars, 55 mph, emergency",
            source: "Operation Lifesaver, the long end of 90–120 cars",
            figure: MILE_M,
            model: d(120, 55.0, &em),
            unit: "m",
        },
        Row {
            case: "150 loaded cars, 50 mph, emergency",
            source: "\"8,000 feet\" (rule quoted on a Q&A page, application not stated)",
            figure: 8_000.0 * FT_M,
            model: d(150, 50.0, &em),
            unit: "m",
        },
        Row {
            case: "150 loaded cars, 50 mph, full service",
            source: "the same 8,000 ft, read as a service stop",
            figure: 8_000.0 * FT_M,
            model: d(150, 50.0, &json!({"application": "full_service"})),
            unit: "m",
        },
    ];
    // ECP: the largest published gain (40 % shorter, Barkan's CEE 408 notes) applied to the
    // model's own conventional stop is the shortest ECP stop the evidence allows.
    let conventional = d(100, 55.0, &em);
    rows.push(Row {
        case: "100 loaded cars, 55 mph, ECP emergency",
        source: "ECP 20–40 % shorter (Barkan): 0.6 × the model's conventional stop",
        figure: 0.6 * conventional,
        model: d(100, 55.0, &json!({"application": "emergency", "ecp": true})),
        unit: "m",
    });
    // The 150-car rack of DOT's ECP program in pneumatic mode with rear DP, emergency: "brakes
    // fully actuated after 16 seconds" (TRB 2017). The model's last cylinder reaches 95 % of
    // its target at its onset + τ ln 20; the rack's cars taken as the library's tank cars.
    let rack = scenario(&json!({
        "consist": [
            {"preset": "locomotive_es44ac"},
            {"preset": "tank_car_loaded", "count": 150},
            {"preset": "locomotive_es44ac"}
        ],
        "initial_speed_kmh": 50, "adhesion": {"constant": 0.3},
        "braking": {"pneumatic": {"application": "emergency"}}
    }));
    let p: Pneumatic = rack.braking.pneumatic.expect("pneumatic");
    let last = p.onset_times_s(&rack.vehicles).into_iter().fold(0.0, f64::max);
    rows.push(Row {
        case: "150-car rack, rear DP, emergency: last cylinder at 95 %",
        source: "\"fully actuated after 16 seconds\" (TRB 2017, DOT ECP tests)",
        figure: 16.0,
        model: last + p.cylinder_time_constant_s * 20f64.ln(),
        unit: "s",
    });
    rows
}

fn markdown(rows: &[Row]) -> String {
    let mut t = String::from(
        "| case | source | source's figure | model (nominal) | difference | within 15 % |\n|---|---|---|---|---|---|\n",
    );
    for r in rows {
        let prec = if r.unit == "s" { 1 } else { 0 };
        t += &format!(
            "| {} | {} | {:.prec$} {} | {:.prec$} {} | {:+.0} % | {} |\n",
            r.case,
            r.source,
            r.figure,
            r.unit,
            r.model,
            r.unit,
            100.0 * r.difference(),
            if r.passes() { "yes" } else { "**no**" },
        );
    }
    t
}

#[test]
fn the_nominal_model_against_every_observed_stop_found() {
    let rows = rows();
    let table = markdown(&rows);
    println!("{table}");
    let doc = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/docs/airbrake.md")).unwrap();
    let quoted = doc
        .split("<!-- evidence -->\n")
        .nth(1)
        .and_then(|rest| rest.split("<!-- /evidence -->").next())
        .expect("docs/airbrake.md has the evidence markers");
    assert_eq!(quoted.trim(), table.trim(), "docs/airbrake.md's evidence table is stale: copy the printed one");
    // The gate holds where docs/airbrake.md says it does, and the rows it calls open are open:
    // when a change closes one, this fails until the docs say so.
    let open = [
        "100 loaded cars, 55 mph, emergency",
        "120 loaded cars, 55 mph, emergency",
        "150 loaded cars, 50 mph, emergency",
        "150 loaded cars, 50 mph, full service",
    ];
    for r in &rows {
        let listed_open = open.contains(&r.case);
        assert_eq!(r.passes(), !listed_open, "{}: {:+.1} %", r.case, 100.0 * r.difference());
    }
}
