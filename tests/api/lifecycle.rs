//! Graceful shutdown: in-process through the shutdown handle, and the binary under SIGTERM.

use crate::helpers::{slow_request, spawn_app, spawn_app_with};
use std::io::{BufRead, BufReader};
use std::process::{Command, Stdio};
use std::time::Duration;

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn shutdown_lets_an_in_flight_request_finish() {
    let app = spawn_app().await;
    let (client, url) = (app.client.clone(), app.url("/predict"));
    let in_flight = tokio::spawn(async move {
        let r = client.post(url).json(&slow_request(300)).send().await.expect("POST");
        (r.status().as_u16(), r.json::<serde_json::Value>().await.expect("JSON"))
    });
    app.wait_busy(1).await;
    app.shutdown.shutdown();
    assert!(!app.state.ready(), "not ready while draining");
    let (status, body) = in_flight.await.expect("task");
    assert_eq!(status, 200, "{body}");
    assert_eq!(body["stopped"], true);
    let stopped = tokio::time::timeout(Duration::from_secs(20), app.server).await;
    assert!(matches!(stopped, Ok(Ok(Ok(())))), "server ended cleanly");
    assert!(app.client.get(format!("http://{}/healthz", app.addr)).send().await.is_err(), "no longer listening");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn shutdown_under_load_answers_every_admitted_request() {
    // Two running and two queued simulations (pool of 2, queue of 2) when the shutdown comes:
    // all four are answered with their prediction.
    let app = spawn_app_with(|s| {
        s.pool.threads = 2;
        s.pool.queue = 2;
    })
    .await;
    let mut in_flight = Vec::new();
    for wagons in [300, 301, 302, 303] {
        let (client, url) = (app.client.clone(), app.url("/predict"));
        in_flight.push(tokio::spawn(async move {
            let r = client.post(url).json(&slow_request(wagons)).send().await.expect("POST");
            (r.status().as_u16(), r.json::<serde_json::Value>().await.expect("JSON"))
        }));
    }
    app.wait_busy(2).await;
    while app.state.pool.admitted() < 4 {
        tokio::time::sleep(Duration::from_millis(5)).await;
    }
    app.shutdown.shutdown();
    for t in in_flight {
        let (status, body) = t.await.expect("task");
        assert_eq!(status, 200, "{body}");
        assert_eq!(body["stopped"], true);
    }
    let stopped = tokio::time::timeout(Duration::from_secs(60), app.server).await;
    assert!(matches!(stopped, Ok(Ok(Ok(())))), "server ended cleanly");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn shutdown_does_not_wait_beyond_the_grace_period() {
    let app = spawn_app_with(|s| s.server.shutdown_grace_s = 0.1).await;
    let (client, url) = (app.client.clone(), app.url("/predict"));
    let in_flight = tokio::spawn(async move { client.post(url).json(&slow_request(399)).send().await.is_ok() });
    app.wait_busy(1).await;
    app.shutdown.shutdown();
    let stopped = tokio::time::timeout(Duration::from_secs(20), app.server).await;
    assert!(matches!(stopped, Ok(Ok(Ok(())))), "server ended");
    assert_eq!(app.state.pool.busy(), 1, "the server stopped at the grace bound, before the simulation ended");
    // The cut-off request gets no answer.
    let _ = in_flight.await;
}

#[test]
fn the_binary_serves_with_config_file_and_env_overrides_and_stops_on_sigterm() {
    let dir = std::env::temp_dir().join(format!("ptc-brake-serve-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    let file = dir.join("local.toml");
    std::fs::write(&file, "[pool]\nthreads = 1\nqueue = 1\n").expect("write config");
    let mut child = Command::new(env!("CARGO_BIN_EXE_ptc-brake"))
        .args(["serve", "--bind", "127.0.0.1:0", "--config"])
        .arg(&file)
        .env("PTC_BRAKE__TELEMETRY__FORMAT", "json")
        .env("PTC_BRAKE__POOL__QUEUE", "2")
        .env_remove("RUST_LOG")
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .expect("start ptc-brake serve");
    let stdout = child.stdout.take().expect("stdout");
    let mut lines = BufReader::new(stdout).lines();
    // The first JSON line is the "listening" event with the bound address.
    let listening: serde_json::Value = loop {
        let line = lines.next().expect("a log line").expect("utf-8");
        let v: serde_json::Value = serde_json::from_str(&line).expect("JSON log line");
        if v["message"] == "listening" {
            break v;
        }
    };
    let addr = listening["addr"].as_str().expect("addr").to_string();
    assert_eq!(listening["threads"].as_u64(), Some(1), "--config applied");
    assert_eq!(listening["capacity"].as_u64(), Some(1 + 2), "PTC_BRAKE__POOL__QUEUE overrides the file");
    let rt = tokio::runtime::Builder::new_current_thread().enable_all().build().expect("runtime");
    rt.block_on(async {
        let r = reqwest::get(format!("http://{addr}/healthz")).await.expect("GET");
        assert_eq!(r.status(), 200);
    });
    let killed = Command::new("kill").args(["-TERM", &child.id().to_string()]).status().expect("kill");
    assert!(killed.success());
    let t0 = std::time::Instant::now();
    loop {
        if let Some(status) = child.try_wait().expect("wait") {
            assert!(status.success(), "exit status {status}");
            break;
        }
        assert!(t0.elapsed() < Duration::from_secs(20), "did not stop on SIGTERM");
        std::thread::sleep(Duration::from_millis(20));
    }
}

#[test]
fn the_binary_refuses_a_queue_that_cannot_finish_within_the_request_timeout() {
    // 2 threads, 20 s budgets, 60 s timeout: at most 4 places may wait.
    let out = Command::new(env!("CARGO_BIN_EXE_ptc-brake"))
        .args(["serve", "--bind", "127.0.0.1:0"])
        .env("PTC_BRAKE__POOL__THREADS", "2")
        .env("PTC_BRAKE__POOL__QUEUE", "16")
        .output()
        .expect("run ptc-brake serve");
    assert_eq!(out.status.code(), Some(2), "refused at start-up");
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("pool.queue: must be at most 4") && err.contains("got 16"), "{err}");
}
