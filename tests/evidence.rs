//! The air brake against evidence (docs/airbrake.md, "Sources of the defaults" and "Observed
//! stops"): the force-side stand-ins of model m5, stated explicitly, give m5's numbers to the
//! bit; and the nominal answer (the sourced defaults, nothing added) against every published
//! stop or rule found, with the issue's gate: not shorter than the source's figure by more than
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
/// The issue's gate: the model may be shorter (faster) than a source by at most this share.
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
    // minimum with a zero limit dipped below zero), which moved these stops 12 cm shorter, and
    // again once a locomotive without its dynamic brake carried no controller (model m9: its
    // reference model had acted on nothing and only shaped the steps), 2 mm.
    let standin = json!({"net_braking_ratio": STAND_IN_LOADED_NBR, "rigging_efficiency": STAND_IN_RIGGING_EFFICIENCY});
    let mut em = train(100, 55.0, json!({"application": "emergency"}), standin.clone());
    // The speed m5 was run at (88.514 km/h, 55 mph to the metre per hour).
    em["initial_speed_kmh"] = json!(88.514);
    assert_eq!(stop(&em), (865.7961885267748, 60.9893716219645), "the issue's train, emergency");
    // Loaded and empty cars together, full service: the empty car's stand-in was 0.25.
    let mut mixed = train(60, 55.0, json!({"application": "full_service"}), standin);
    mixed["initial_speed_kmh"] = json!(88.514);
    mixed["consist"].as_array_mut().unwrap().push(json!({
        "preset": "covered_hopper_empty", "count": 40,
        "brake": {"net_braking_ratio": STAND_IN_EMPTY_NBR, "rigging_efficiency": STAND_IN_RIGGING_EFFICIENCY}
    }));
    assert_eq!(stop(&mixed), (973.7692579546623, 64.98541843067521), "60 loaded + 40 empty, full service");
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

/// The issue's train (3 ES44AC + 100 loaded hoppers, emergency from 55 mph, no dynamic brake,
/// μ 0.3) at the service's default fidelity, with `uncertainty` as given: the nominal, and the
/// P50, P95 and P99 of 1,000 draws (seed 1).
fn confidence_of_the_issues_train(uncertainty: Value) -> [f64; 4] {
    let mut v = train(100, 55.0, json!({"application": "emergency"}), json!({}));
    v["model"] = json!({});
    uncertainty.as_object().expect("an object").iter().fold(&mut v["uncertainty"], |u, (k, x)| {
        u[k] = x.clone();
        u
    });
    v["uncertainty"]["confidence"] = json!([0.5, 0.95, 0.99]);
    let p = run(&scenario(&v));
    let d = p.distribution.expect("sampled");
    assert_eq!(d.not_stopped_share, 0.0, "every draw stops");
    let q: Vec<f64> = d.quantiles.iter().map(|q| q.stopping_distance_m.expect("stopped")).collect();
    [p.stopping_distance_m.expect("stopped"), q[0], q[1], q[2]]
}

#[test]
fn the_default_confidence_covers_what_a_back_office_does_not_know() {
    let zero = |names: &[&str]| Value::Object(names.iter().map(|n| (n.to_string(), json!(0.0))).collect());
    let per_car = ["car_brake_force_relative_sd", "car_shoe_friction_relative_sd", "car_mass_relative_sd"];
    let train_wide = [
        "adhesion_relative_sd",
        "mass_relative_sd",
        "brake_force_relative_sd",
        "propagation_relative_sd",
        "cylinder_time_relative_sd",
    ];
    let rows = [
        ("every factor at its default spread", json!({})),
        ("the train-wide factors only", zero(&per_car)),
        ("the per-car factors only", zero(&train_wide)),
    ];
    let mut t = String::from(
        "| 3 ES44AC + 100 loaded, 55 mph, emergency | nominal | P50 | P95 | P99 | P99 against \"a mile or more\" |\n|---|---|---|---|---|---|\n",
    );
    let mut got = Vec::new();
    for (name, u) in rows {
        let [nominal, p50, p95, p99] = confidence_of_the_issues_train(u);
        t += &format!(
            "| {name} | {nominal:.0} m | {p50:.0} m | {p95:.0} m | {p99:.0} m | {:+.0} % |\n",
            100.0 * (p99 / MILE_M - 1.0)
        );
        got.push((nominal, p50, p95, p99));
    }
    println!("{t}");
    let (all, wide, cars) = (got[0], got[1], got[2]);
    // The nominal is the same physics whatever the spread; the quantiles widen with it.
    assert!(all.0 == wide.0 && wide.0 == cars.0, "one nominal");
    assert!(all.0 < all.2 && all.2 < all.3, "P99 above P95 above the nominal: {all:?}");
    // Independent cars average out over a hundred (the spread shrinks about as 1/√100): the
    // per-car factors alone widen the P99 far less than the train-wide ones.
    assert!(cars.3 - cars.0 < 0.25 * (wide.3 - wide.0), "per car {cars:?}, train-wide {wide:?}");
    for file in ["docs/airbrake.md", "README.md"] {
        let doc = std::fs::read_to_string(format!("{}/{file}", env!("CARGO_MANIFEST_DIR"))).unwrap();
        let quoted = doc
            .split("<!-- confidence -->\n")
            .nth(1)
            .and_then(|rest| rest.split("<!-- /confidence -->").next())
            .unwrap_or_else(|| panic!("{file} has the confidence markers"));
        assert_eq!(quoted.trim(), t.trim(), "{file}'s confidence table is stale: copy the printed one");
    }
}

/// docs/service.md's table of the uncertainty's fields states each spread's default as the
/// engine has it.
#[test]
fn the_service_docs_state_the_sourced_spreads() {
    let d = ptc_brake::engine::ptc::SOURCED;
    let doc = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/docs/service.md")).unwrap();
    for (name, sd) in [
        ("adhesion_relative_sd", d.adhesion_relative_sd),
        ("mass_relative_sd", d.mass_relative_sd),
        ("brake_force_relative_sd", d.brake_force_relative_sd),
        ("propagation_relative_sd", d.propagation_relative_sd),
        ("cylinder_time_relative_sd", d.cylinder_time_relative_sd),
        ("car_brake_force_relative_sd", d.car_brake_force_relative_sd),
        ("car_shoe_friction_relative_sd", d.car_shoe_friction_relative_sd),
        ("car_mass_relative_sd", d.car_mass_relative_sd),
    ] {
        let row =
            doc.lines().find(|l| l.starts_with(&format!("| `{name}` |"))).unwrap_or_else(|| panic!("{name}'s row"));
        let stated: f64 = row.trim_end_matches('|').rsplit('|').next().unwrap().trim().parse().expect("a number");
        assert_eq!(stated, sd, "{name}");
    }
}
