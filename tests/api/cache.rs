//! Canonical-form caching, single flight, failures not cached, quantization.

use crate::helpers::{notch_request, numbers, slow_request, spawn_app, spawn_app_with};
use serde_json::json;

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_respelled_request_is_a_hit_with_identical_numbers() {
    let app = spawn_app().await;
    let first = app.predict(&notch_request()).await;
    assert_eq!(first["cache"], "miss");
    // Keys reordered, defaults written out, integers as floats, a preset run split in two.
    let respelled = json!({
        "model": {"solver": "implicit", "resistance": "seed", "fidelity": "full", "aero_drag": true,
                  "coupler": {"linear": {}}, "rtol": 1e-6},
        "output": {"trace": false},
        "track": {"gradient_permille": [], "curves": []},
        "braking": {"control": {"notch": 2}, "application_ramp_s": 4.0, "application_delay_s": 1.0, "motor": "dc",
                    "air_brake": {"torque_nm": 5000.0, "on_below_kmh": 15.0, "full_at_kmh": 5.0}},
        "adhesion": {"constant": 0.40},
        "initial_speed_kmh": 54.0,
        "consist": [{"count": 1, "preset": "locomotive_sd90mac"}, {"preset": "wagon_loaded"},
                    {"preset": "wagon_loaded", "count": 1}]
    });
    let second = app.predict(&respelled).await;
    assert_eq!(second["cache"], "hit");
    assert_eq!(second["stopping_distance_m"], first["stopping_distance_m"]);
    assert_eq!(numbers(&second), numbers(&first));
    assert_eq!(app.simulations(), 1);
    // A different question is a miss.
    let mut other = notch_request();
    other["initial_speed_kmh"] = json!(55);
    assert_eq!(app.predict(&other).await["cache"], "miss");
    assert_eq!(app.simulations(), 2);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn ten_concurrent_identical_requests_run_one_simulation() {
    let app = spawn_app().await;
    let body = slow_request(120);
    let mut handles = Vec::new();
    for _ in 0..10 {
        let (client, url, body) = (app.client.clone(), app.url("/predict"), body.clone());
        handles.push(tokio::spawn(async move {
            let r = client.post(url).json(&body).send().await.expect("POST");
            assert_eq!(r.status(), 200);
            r.json::<serde_json::Value>().await.expect("JSON")
        }));
    }
    let mut answers = Vec::new();
    for h in handles {
        answers.push(h.await.expect("task"));
    }
    assert_eq!(app.simulations(), 1, "exactly one simulation for ten identical requests");
    let misses = answers.iter().filter(|a| a["cache"] == "miss").count();
    assert_eq!(misses, 1);
    for a in &answers {
        assert_eq!(numbers(a), numbers(&answers[0]));
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn failures_are_not_cached() {
    let app = spawn_app_with(|s| s.pool.simulation_budget_ms = 1).await;
    let body = slow_request(100);
    app.post("/predict", &body).await.problem(504);
    app.post("/predict", &body).await.problem(504);
    assert_eq!(app.simulations(), 2, "the failure was not served from the cache");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn quantization_is_conservative_and_echoes_the_simulated_inputs() {
    let app = spawn_app_with(|s| {
        s.cache.quantize.enabled = true;
        s.cache.quantize.speed_step_kmh = 5.0;
        s.cache.quantize.mu_step = 0.05;
    })
    .await;
    let mut body = notch_request();
    body["initial_speed_kmh"] = json!(51.2);
    body["adhesion"] = json!({"constant": 0.33});
    let a = app.predict(&body).await;
    assert_eq!(a["simulated_inputs"]["initial_speed_kmh"], 55.0);
    assert_eq!(a["simulated_inputs"]["adhesion"]["constant"], 0.3);
    assert_eq!(a["initial_speed_kmh"], 55.0);
    body["initial_speed_kmh"] = json!(53.9);
    body["adhesion"] = json!({"constant": 0.349});
    let b = app.predict(&body).await;
    assert_eq!(b["cache"], "hit", "same quantized question");
    // Conservative: at least the distance of the exact question.
    let exact = spawn_app().await;
    let e = exact.predict(&body).await;
    let (q, x) =
        (b["stopping_distance_m"].as_f64().unwrap_or(0.0), e["stopping_distance_m"].as_f64().unwrap_or(f64::MAX));
    assert!(q >= x, "quantized {q} < exact {x}");
    assert!(e.get("simulated_inputs").is_none());
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_full_cache_evicts_and_counts_it() {
    let evictions = |text: &str| -> f64 {
        text.lines()
            .filter(|l| l.starts_with("ptc_brake_cache_evictions_total{cause=\"size\"}"))
            .filter_map(|l| l.rsplit(' ').next()?.parse::<f64>().ok())
            .sum()
    };
    let app = spawn_app_with(|s| s.cache.max_size_kib = 4).await;
    let (_, before) = app.get_text("/metrics").await;
    for v in [40, 41, 42, 43, 44] {
        let mut r = notch_request();
        r["initial_speed_kmh"] = json!(v);
        app.predict(&r).await;
    }
    let (_, after) = app.get_text("/metrics").await;
    assert!(evictions(&after) >= evictions(&before) + 1.0, "{after}");
    assert!(app.state.cache.entries().await <= 2);
}
