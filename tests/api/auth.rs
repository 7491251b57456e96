//! Optional bearer-token authentication: off by default; with `auth.tokens`, the simulation
//! routes (predict, batch, enforcement, spacing) answer 401 problem+json without a valid token, the operational routes stay
//! open.

use crate::helpers::{notch_request, spawn_app, spawn_app_with, TestApp};
use serde_json::{json, Value};
use std::io::{BufRead, BufReader};
use std::process::{Command, Stdio};
use std::time::Duration;

const TOKEN: &str = "test-token-0123456789abcdef";
const OTHER: &str = "other-token-0123456789abcdef";

async fn send(
    app: &TestApp,
    method: &str,
    path: &str,
    body: Option<&Value>,
    auth: Option<&str>,
) -> crate::helpers::Answer {
    let mut r = match method {
        "GET" => app.client.get(app.url(path)),
        _ => app.client.post(app.url(path)),
    };
    if let Some(b) = body {
        r = r.json(b);
    }
    if let Some(a) = auth {
        r = r.header("authorization", a);
    }
    let res = r.send().await.expect("request");
    let status = res.status().as_u16();
    let headers = res.headers().clone();
    let text = res.text().await.expect("body");
    crate::helpers::Answer { status, headers, body: serde_json::from_str(&text).unwrap_or(Value::Null) }
}

fn protected() -> Vec<(&'static str, String, Option<Value>)> {
    vec![
        ("POST", "/predict".into(), Some(notch_request())),
        ("GET", "/predict?locomotives=1&wagons=2&speed_kmh=54&mu=0.4&motor=dc&notch=2".into(), None),
        ("POST", "/predict/batch".into(), Some(json!([notch_request()]))),
        ("POST", "/spacing".into(), Some(json!({"follower": notch_request(), "gap_m": 1000, "safety_margin_m": 100}))),
        (
            "POST",
            "/enforcement".into(),
            Some(json!({"train": notch_request(), "target": {"distance_m": 900, "speed_kmh": 0}})),
        ),
    ]
}

#[tokio::test]
async fn off_by_default() {
    let app = spawn_app().await;
    assert!(app.state.settings.auth.tokens.is_empty());
    for (m, path, body) in protected() {
        let a = send(&app, m, &path, body.as_ref(), None).await;
        assert_eq!(a.status, 200, "{m} {path}: {}", a.body);
    }
}

#[tokio::test]
async fn without_or_with_a_wrong_token_protected_routes_answer_401() {
    let app = spawn_app_with(|s| s.auth.tokens = vec![TOKEN.into(), OTHER.into()]).await;
    let wrong = [
        None,
        Some(format!("Bearer {TOKEN}x")),
        Some(format!("Bearer {}", &TOKEN[..TOKEN.len() - 1])),
        Some("Bearer ".to_string()),
        Some(format!("Basic {TOKEN}")),
        Some(TOKEN.to_string()),
    ];
    for (m, path, body) in protected() {
        for auth in &wrong {
            let a = send(&app, m, &path, body.as_ref(), auth.as_deref()).await;
            let p = a.problem(401);
            assert_eq!(p["type"], "/problems/unauthorized", "{m} {path} {auth:?}");
            assert_eq!(a.headers.get("www-authenticate").and_then(|v| v.to_str().ok()), Some("Bearer"));
        }
    }
    assert_eq!(app.simulations(), 0, "a refused request runs nothing");
    for (m, path, body) in protected() {
        for t in [TOKEN, OTHER] {
            let a = send(&app, m, &path, body.as_ref(), Some(&format!("Bearer {t}"))).await;
            assert_eq!(a.status, 200, "{m} {path}: {}", a.body);
        }
        // The scheme is case-insensitive.
        let a = send(&app, m, &path, body.as_ref(), Some(&format!("bearer {TOKEN}"))).await;
        assert_eq!(a.status, 200, "{m} {path}: {}", a.body);
    }
}

#[tokio::test]
async fn operational_routes_stay_open() {
    let app = spawn_app_with(|s| s.auth.tokens = vec![TOKEN.into()]).await;
    for path in ["/healthz", "/readyz", "/metrics", "/openapi.json"] {
        let (status, _) = app.get_text(path).await;
        assert_eq!(status, 200, "{path}");
    }
    // An unknown route is still a 404, not a 401.
    app.get("/nope").await.problem(404);
}

#[test]
fn tokens_come_from_the_environment_and_short_ones_are_refused() {
    let bin = env!("CARGO_BIN_EXE_ptc-brake");
    let short = Command::new(bin)
        .args(["serve", "--bind", "127.0.0.1:0"])
        .env("PTC_BRAKE__AUTH__TOKENS", "short")
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .output()
        .expect("run ptc-brake serve");
    assert_eq!(short.status.code(), Some(2), "a short token stops the start-up");
    assert!(String::from_utf8_lossy(&short.stderr).contains("auth.tokens"));

    let mut child = Command::new(bin)
        .args(["serve", "--bind", "127.0.0.1:0"])
        .env("PTC_BRAKE__AUTH__TOKENS", format!("{TOKEN},{OTHER}"))
        .env("PTC_BRAKE__TELEMETRY__FORMAT", "json")
        .env_remove("RUST_LOG")
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .expect("start ptc-brake serve");
    let mut lines = BufReader::new(child.stdout.take().expect("stdout")).lines();
    let addr = loop {
        let line = lines.next().expect("a log line").expect("utf-8");
        let v: Value = serde_json::from_str(&line).expect("JSON log line");
        if v["message"] == "listening" {
            break v["addr"].as_str().expect("addr").to_string();
        }
    };
    let rt = tokio::runtime::Builder::new_current_thread().enable_all().build().expect("runtime");
    rt.block_on(async {
        let c = reqwest::Client::builder().timeout(Duration::from_secs(60)).build().expect("client");
        let url = format!("http://{addr}/predict");
        let r = c.post(&url).json(&notch_request()).send().await.expect("POST");
        assert_eq!(r.status(), 401);
        for t in [TOKEN, OTHER] {
            let r = c.post(&url).bearer_auth(t).json(&notch_request()).send().await.expect("POST");
            assert_eq!(r.status(), 200, "token {t}");
        }
    });
    let _ = Command::new("kill").args(["-TERM", &child.id().to_string()]).status();
    let t0 = std::time::Instant::now();
    while child.try_wait().expect("wait").is_none() {
        assert!(t0.elapsed() < Duration::from_secs(20), "did not stop on SIGTERM");
        std::thread::sleep(Duration::from_millis(20));
    }
}
