//! `spawn_app()` and typed helpers.

use ptc_brake::service::startup::StartupError;
use ptc_brake::service::state::SharedState;
use ptc_brake::service::{Application, Settings, ShutdownHandle};
use serde_json::{json, Value};
use std::net::SocketAddr;
use std::time::{Duration, Instant};
use tokio::task::JoinHandle;

/// A running app.
pub struct TestApp {
    pub addr: SocketAddr,
    pub client: reqwest::Client,
    pub state: SharedState,
    pub shutdown: ShutdownHandle,
    pub server: JoinHandle<Result<(), StartupError>>,
}

/// An answer: status, headers, parsed JSON body (Null when not JSON).
pub struct Answer {
    pub status: u16,
    pub headers: reqwest::header::HeaderMap,
    pub body: Value,
}

impl Answer {
    pub fn content_type(&self) -> &str {
        self.headers.get("content-type").and_then(|v| v.to_str().ok()).unwrap_or("")
    }

    /// Asserts this is a problem+json answer with `status`, and returns its body.
    pub fn problem(&self, status: u16) -> &Value {
        assert_eq!(self.status, status, "body: {}", self.body);
        assert!(self.content_type().starts_with("application/problem+json"), "content-type {}", self.content_type());
        for k in ["type", "title", "status", "detail", "instance", "request_id"] {
            assert!(self.body.get(k).is_some(), "problem lacks {k}: {}", self.body);
        }
        assert_eq!(self.body["status"], status);
        let header_id = self.headers.get("x-request-id").and_then(|v| v.to_str().ok()).unwrap_or_default();
        assert_eq!(self.body["request_id"], header_id, "request id in body and header");
        &self.body
    }
}

pub async fn spawn_app() -> TestApp {
    spawn_app_with(|_| {}).await
}

/// Spawns an app on 127.0.0.1:0 with settings adjusted by `f`.
pub async fn spawn_app_with(f: impl FnOnce(&mut Settings)) -> TestApp {
    let mut settings = Settings::defaults().expect("embedded defaults load");
    settings.server.bind = "127.0.0.1:0".into();
    settings.server.shutdown_grace_s = 20.0;
    f(&mut settings);
    let app = Application::build(settings).await.expect("app builds");
    let addr = app.local_addr();
    let state = app.state();
    let shutdown = app.shutdown_handle();
    let server = tokio::spawn(app.run_until_stopped());
    let client = reqwest::Client::builder().timeout(Duration::from_secs(120)).build().expect("client");
    TestApp { addr, client, state, shutdown, server }
}

impl TestApp {
    pub fn url(&self, path: &str) -> String {
        format!("http://{}{}", self.addr, path)
    }

    async fn answer(r: reqwest::Response) -> Answer {
        let status = r.status().as_u16();
        let headers = r.headers().clone();
        let text = r.text().await.expect("body");
        let body = serde_json::from_str(&text).unwrap_or(Value::Null);
        Answer { status, headers, body }
    }

    pub async fn get(&self, path: &str) -> Answer {
        Self::answer(self.client.get(self.url(path)).send().await.expect("GET")).await
    }

    pub async fn get_text(&self, path: &str) -> (u16, String) {
        let r = self.client.get(self.url(path)).send().await.expect("GET");
        (r.status().as_u16(), r.text().await.expect("body"))
    }

    pub async fn post(&self, path: &str, body: &Value) -> Answer {
        Self::answer(self.client.post(self.url(path)).json(body).send().await.expect("POST")).await
    }

    pub async fn post_raw(&self, path: &str, body: impl Into<reqwest::Body>) -> Answer {
        let r = self
            .client
            .post(self.url(path))
            .header("content-type", "application/json")
            .body(body)
            .send()
            .await
            .expect("POST");
        Self::answer(r).await
    }

    /// POST /predict, expecting 200; returns the prediction.
    pub async fn predict(&self, body: &Value) -> Value {
        let a = self.post("/predict", body).await;
        assert_eq!(a.status, 200, "{}", a.body);
        a.body
    }

    /// Simulations this app has started.
    pub fn simulations(&self) -> u64 {
        self.state.pool.simulations_started()
    }

    /// Waits until `n` simulations run (panics after 30 s).
    pub async fn wait_busy(&self, n: usize) {
        let t0 = Instant::now();
        while self.state.pool.busy() < n {
            assert!(t0.elapsed() < Duration::from_secs(30), "no simulation started");
            tokio::time::sleep(Duration::from_millis(5)).await;
        }
    }
}

/// The runnable notch example of the README and the docs (≈257 m), the one request fixture.
pub fn notch_request() -> Value {
    serde_json::from_str(include_str!("../../examples/requests/notch2-three-cars.json")).expect("the example parses")
}

/// A request that takes a few hundred milliseconds to a few seconds: a long consist.
pub fn slow_request(wagons: u32) -> Value {
    json!({"consist":[{"preset":"locomotive_sd90mac","count":1},{"preset":"wagon_loaded","count":wagons}],
           "initial_speed_kmh":54,"adhesion":{"constant":0.4},
           "braking":{"motor":"dc","control":{"notch":2}},
           // Full fidelity on purpose: the tests need it in flight for a while, and the hybrid
           // that `auto` picks for a long train finishes it in tens of milliseconds.
           "model":{"fidelity":"full"}})
}

/// A prediction without the fields that legitimately differ between two answers.
pub fn numbers(p: &Value) -> Value {
    let mut p = p.clone();
    if let Some(o) = p.as_object_mut() {
        o.remove("cache");
        if let Some(s) = o.get_mut("solver").and_then(Value::as_object_mut) {
            s.remove("wall_time_ms");
        }
    }
    p
}
