//! The lumped vehicles' answers to the last bit: the cost work on the reduced fidelity and the
//! hybrid one's lumped wagons (BENCHMARKS.md, "Reduced model cost") was required to leave
//! every prediction bit-identical, and `tests/solver_bits.rs` runs neither fidelity. This pins
//! three long trains: 150 vehicles at notch 2 reduced and hybrid, and the air-braked 52-vehicle
//! example reduced.
//!
//! `tests/data/reduced-bits.json` holds, per case, every scalar of the prediction (the solver's
//! wall time and the model version left out), the pneumatic report, and a 64-bit FNV-1a hash
//! of the bits of the per-axle peak creep and of the coupler envelope, front to back, so that
//! a bit moved in any of those numbers shows. It was written from the CLI's output of the code
//! before that work (the JSON's shortest decimals read back to the same bits). Regenerate deliberately with
//! `UPDATE_SNAPSHOTS=1 cargo test --release --test reduced_bits` and say why in the commit.

mod common;
use common::*;
use serde_json::{json, Map, Value};

/// The coupler envelope's numbers, hashed in this order per coupler.
const ENVELOPE_KEYS: [&str; 6] = [
    "max_buff_kn",
    "max_draft_kn",
    "max_buff_time_s",
    "max_buff_position_m",
    "max_draft_time_s",
    "max_draft_position_m",
];

fn notch2_150(fidelity: &str) -> Value {
    json!({
        "consist": [{"preset": "locomotive_sd90mac"}, {"preset": "wagon_loaded", "count": 149}],
        "initial_speed_kmh": 54, "adhesion": {"constant": 0.4},
        "braking": {"motor": "dc", "control": {"notch": 2}},
        "model": {"resistance": "seed", "fidelity": fidelity}
    })
}

fn air_50_reduced() -> Value {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/examples/requests/airbrake-50-uncertain.json");
    let mut r: Value = serde_json::from_str(&std::fs::read_to_string(path).expect("example committed")).unwrap();
    let o = r.as_object_mut().unwrap();
    o.remove("uncertainty");
    o.insert("model".into(), json!({"fidelity": "reduced"}));
    r
}

/// 64-bit FNV-1a over the little-endian bytes of each f64's bits.
struct Fnv(u64);

impl Default for Fnv {
    fn default() -> Self {
        Fnv(0xcbf2_9ce4_8422_2325)
    }
}

impl Fnv {
    fn add(&mut self, x: f64) {
        for b in x.to_bits().to_le_bytes() {
            self.0 = (self.0 ^ b as u64).wrapping_mul(0x0000_0100_0000_01b3);
        }
    }
    fn hex(&self) -> String {
        format!("{:016x}", self.0)
    }
}

/// What the snapshot keeps of a prediction (see the module documentation).
fn digest(p: &Value) -> Value {
    let mut d = Map::new();
    for (k, v) in p.as_object().unwrap() {
        // The model version is a label: bumping it moves no answer.
        if !v.is_array() && !v.is_object() && k != "model_version" {
            d.insert(k.clone(), v.clone());
        }
    }
    let mut solver = p["solver"].clone();
    solver.as_object_mut().unwrap().remove("wall_time_ms");
    d.insert("solver".into(), solver);
    d.insert("pneumatic".into(), p["pneumatic"].clone());
    d.insert("lockup_vehicles".into(), p["lockup_vehicles"].clone());
    let mut creep = Fnv::default();
    for axles in p["peak_normalized_creep_by_axle"].as_array().unwrap() {
        for f in axles.as_array().unwrap() {
            creep.add(f.as_f64().unwrap());
        }
    }
    d.insert("peak_normalized_creep_fnv1a".into(), json!(creep.hex()));
    let mut envelope = Fnv::default();
    for c in p["coupler_envelope"].as_array().unwrap() {
        for k in ENVELOPE_KEYS {
            envelope.add(c[k].as_f64().unwrap());
        }
    }
    d.insert("coupler_envelope_fnv1a".into(), json!(envelope.hex()));
    Value::Object(d)
}

#[test]
fn lumped_vehicles_give_the_recorded_answers_to_the_bit() {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/data/reduced-bits.json");
    let cases = [
        ("notch2-150-reduced", notch2_150("reduced")),
        ("notch2-150-hybrid", notch2_150("hybrid")),
        ("airbrake-50-reduced", air_50_reduced()),
    ];
    let mut now = Map::new();
    for (id, request) in &cases {
        let p = serde_json::to_value(run(&scenario(request))).unwrap();
        now.insert(id.to_string(), digest(&p));
    }
    assert_matches_snapshot(path, &Value::Object(now));
}
