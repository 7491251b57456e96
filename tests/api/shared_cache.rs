//! The Redis cache shared by replicas, against a real `redis-server` started on a free loopback
//! port: sharing between two replicas, single flight across them, outage (slow, then gone) and
//! recovery.

use crate::helpers::{notch_request, numbers, slow_request, spawn_app_with, TestApp};
use serde_json::{json, Value};
use std::io::{Read, Write};
use std::net::{TcpListener, TcpStream};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

/// A `redis-server` of its own on 127.0.0.1, without persistence, killed on drop.
struct RedisServer {
    port: u16,
    child: Option<Child>,
    dir: std::path::PathBuf,
}

fn free_port() -> u16 {
    let l = TcpListener::bind("127.0.0.1:0").expect("bind 127.0.0.1:0");
    l.local_addr().expect("local address").port()
}

fn ping(port: u16) -> bool {
    let Ok(mut s) = TcpStream::connect_timeout(&([127, 0, 0, 1], port).into(), Duration::from_millis(200)) else {
        return false;
    };
    let _ = s.set_read_timeout(Some(Duration::from_millis(500)));
    let mut buf = [0u8; 7];
    s.write_all(b"PING\r\n").is_ok() && s.read_exact(&mut buf).is_ok() && &buf == b"+PONG\r\n"
}

impl RedisServer {
    fn start() -> Self {
        let port = free_port();
        let dir = std::env::temp_dir().join(format!("ptc-brake-redis-{}-{port}", std::process::id()));
        std::fs::create_dir_all(&dir).expect("redis dir");
        let mut r = Self { port, child: None, dir };
        r.restart();
        r
    }

    /// Starts (again) on the same port and waits until it answers PING.
    fn restart(&mut self) {
        let child = Command::new("redis-server")
            .args(["--port", &self.port.to_string(), "--bind", "127.0.0.1", "--save", "", "--appendonly", "no"])
            .arg("--dir")
            .arg(&self.dir)
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn();
        let child = match child {
            Ok(c) => c,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
                panic!("redis-server is not installed: run the suite with scripts/test, which installs it (Debian package redis-server)")
            }
            Err(e) => panic!("cannot start redis-server: {e}"),
        };
        self.child = Some(child);
        let t0 = Instant::now();
        while !ping(self.port) {
            assert!(t0.elapsed() < Duration::from_secs(10), "redis-server did not answer PING on port {}", self.port);
            std::thread::sleep(Duration::from_millis(20));
        }
    }

    fn url(&self) -> String {
        format!("redis://127.0.0.1:{}/0", self.port)
    }

    fn pid(&self) -> String {
        self.child.as_ref().map(|c| c.id().to_string()).expect("running")
    }

    fn signal(&self, sig: &str) {
        let ok = Command::new("kill").args([sig, &self.pid()]).status().expect("kill").success();
        assert!(ok, "kill {sig}");
    }

    fn stop(&mut self) {
        if let Some(mut c) = self.child.take() {
            let _ = c.kill();
            let _ = c.wait();
        }
    }
}

impl Drop for RedisServer {
    fn drop(&mut self) {
        if let Some(c) = self.child.as_mut() {
            // A stopped (SIGSTOP) server must be able to die.
            let _ = Command::new("kill").args(["-CONT", &c.id().to_string()]).status();
        }
        self.stop();
        let _ = std::fs::remove_dir_all(&self.dir);
    }
}

/// Sends one command to Redis (RESP over a plain socket) and returns its first reply line.
fn redis_command(port: u16, args: &[&str]) -> String {
    let mut s = TcpStream::connect(("127.0.0.1", port)).expect("connect to redis");
    let mut cmd = format!("*{}\r\n", args.len());
    for a in args {
        cmd.push_str(&format!("${}\r\n{a}\r\n", a.len()));
    }
    s.write_all(cmd.as_bytes()).expect("write");
    let _ = s.set_read_timeout(Some(Duration::from_secs(2)));
    let mut buf = [0u8; 256];
    let n = s.read(&mut buf).expect("read");
    String::from_utf8_lossy(&buf[..n]).lines().next().unwrap_or_default().to_string()
}

async fn replica(redis: &RedisServer) -> TestApp {
    let url = redis.url();
    spawn_app_with(move |s| {
        s.cache.redis_url = url;
        s.cache.redis_retry_ms = 100;
    })
    .await
}

/// POST /predict, expecting 200: the prediction and its `x-cache` header.
async fn predict(app: &TestApp, body: &Value) -> (Value, String) {
    let a = app.post("/predict", body).await;
    assert_eq!(a.status, 200, "{}", a.body);
    let source = a.headers.get("x-cache").and_then(|v| v.to_str().ok()).unwrap_or("(none)").to_string();
    (a.body, source)
}

async fn shared_cache_state(app: &TestApp) -> Value {
    let a = app.get("/readyz").await;
    assert_eq!(a.status, 200, "a replica whose Redis is down stays ready: {}", a.body);
    a.body["shared_cache"].clone()
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn two_replicas_share_one_simulation_through_redis() {
    let redis = RedisServer::start();
    let (a, b) = (replica(&redis).await, replica(&redis).await);
    assert_eq!(shared_cache_state(&a).await, "up");
    let (first, source) = predict(&a, &notch_request()).await;
    assert_eq!((first["cache"].as_str(), source.as_str()), (Some("miss"), "miss"));
    let (second, source) = predict(&b, &notch_request()).await;
    assert_eq!((second["cache"].as_str(), source.as_str()), (Some("hit"), "shared-hit"));
    // Through JSON and back, exactly the same numbers.
    assert_eq!(numbers(&second), numbers(&first));
    let (third, source) = predict(&b, &notch_request()).await;
    assert_eq!((third["cache"].as_str(), source.as_str()), (Some("hit"), "local-hit"));
    assert_eq!((a.simulations(), b.simulations()), (1, 0));
    // A batch on B answers A's result from Redis without simulating.
    let mut other = notch_request();
    other["initial_speed_kmh"] = json!(61);
    predict(&a, &other).await;
    let batch = b.post("/predict/batch", &json!([other, notch_request()])).await;
    assert_eq!(batch.status, 200, "{}", batch.body);
    assert_eq!(batch.body[0]["prediction"]["cache"], "hit");
    assert!(batch.headers.get("x-cache").is_none(), "a batch has no single source");
    assert_eq!(b.simulations(), 0);
    // Without Redis (the default) there is no sharing and /readyz says so.
    let alone = spawn_app_with(|_| {}).await;
    assert_eq!(predict(&alone, &notch_request()).await.1, "miss");
    assert_eq!(shared_cache_state(&alone).await, "off");
    let (_, metrics) = b.get_text("/metrics").await;
    for name in ["ptc_brake_redis_up 1", "ptc_brake_cache_shared_hits_total", "ptc_brake_cache_local_hits_total"] {
        assert!(metrics.contains(name), "{name} missing from /metrics");
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 4)]
async fn ten_identical_requests_over_two_replicas_run_one_simulation() {
    let redis = RedisServer::start();
    let (a, b) = (replica(&redis).await, replica(&redis).await);
    let body = slow_request(120);
    let mut tasks = Vec::new();
    for i in 0..10 {
        let app = if i % 2 == 0 { &a } else { &b };
        let (client, url, body) = (app.client.clone(), app.url("/predict"), body.clone());
        tasks.push(tokio::spawn(async move {
            let r = client.post(url).json(&body).send().await.expect("POST");
            assert_eq!(r.status(), 200);
            let source = r.headers().get("x-cache").and_then(|v| v.to_str().ok()).unwrap_or("").to_string();
            (r.json::<Value>().await.expect("JSON"), source)
        }));
    }
    let mut answers = Vec::new();
    for t in tasks {
        answers.push(t.await.expect("task"));
    }
    assert_eq!(a.simulations() + b.simulations(), 1, "one simulation for ten identical requests on two replicas");
    let sources: Vec<&str> = answers.iter().map(|(_, s)| s.as_str()).collect();
    assert_eq!(sources.iter().filter(|s| **s == "miss").count(), 1, "{sources:?}");
    assert!(sources.contains(&"shared-hit"), "the other replica waited for the result: {sources:?}");
    assert_eq!(answers.iter().filter(|(p, _)| p["cache"] == "miss").count(), 1);
    for (p, _) in &answers {
        assert_eq!(numbers(p), numbers(&answers[0].0));
    }
}

/// Every request during the outage answers 200, and fast: within Redis' timeout (100 ms by
/// default) per call plus the simulation.
async fn answers_fast(app: &TestApp, speed_kmh: f64) -> String {
    let mut body = notch_request();
    body["initial_speed_kmh"] = json!(speed_kmh);
    let t0 = Instant::now();
    let (_, source) = predict(app, &body).await;
    assert!(t0.elapsed() < Duration::from_millis(1500), "took {:?} with Redis unavailable", t0.elapsed());
    source
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn redis_slow_or_gone_costs_no_request_and_sharing_resumes() {
    let mut redis = RedisServer::start();
    let (a, b) = (replica(&redis).await, replica(&redis).await);
    assert_eq!(predict(&a, &notch_request()).await.1, "miss");
    // Slow: the server stops answering but keeps its connections.
    redis.signal("-STOP");
    for i in 0..5 {
        assert_eq!(answers_fast(&b, 40.0 + f64::from(i)).await, "miss");
    }
    assert_eq!(shared_cache_state(&b).await, "down");
    redis.signal("-CONT");
    redis.stop();
    // Gone: connections refused.
    for i in 0..5 {
        answers_fast(&a, 50.0 + f64::from(i)).await;
        assert_eq!(answers_fast(&b, 50.0 + f64::from(i)).await, "miss", "nothing shared while Redis is down");
    }
    assert_eq!(shared_cache_state(&a).await, "down");
    // Back, empty, on the same port: both replicas reconnect by themselves.
    redis.restart();
    let t0 = Instant::now();
    for app in [&a, &b] {
        while shared_cache_state(app).await != "up" {
            assert!(t0.elapsed() < Duration::from_secs(10), "no reconnection to Redis");
            tokio::time::sleep(Duration::from_millis(50)).await;
        }
    }
    assert_eq!(answers_fast(&a, 70.0).await, "miss");
    assert_eq!(answers_fast(&b, 70.0).await, "shared-hit", "sharing resumed");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_lock_left_by_a_dead_replica_lapses_and_another_simulates() {
    let redis = RedisServer::start();
    let app = replica(&redis).await;
    let request: ptc_brake::api::PredictRequest = serde_json::from_value(notch_request()).expect("request");
    let prepared = app.state.prepare(request).expect("valid");
    // A replica took the lock for 600 ms and died: nobody renews or releases it.
    let lock = format!("ptc-brake:lock:{}", prepared.key());
    assert_eq!(redis_command(redis.port, &["SET", &lock, "dead-replica", "NX", "PX", "600"]), "+OK");
    let t0 = Instant::now();
    let (p, source) = predict(&app, &notch_request()).await;
    let waited = t0.elapsed();
    assert_eq!((p["cache"].as_str(), source.as_str()), (Some("miss"), "miss"));
    assert!(waited >= Duration::from_millis(400), "it waited for the lock: {waited:?}");
    assert!(waited < Duration::from_secs(3), "not for redis_wait_ms (21 s): {waited:?}");
    // Its own lock is gone, its result stored.
    assert_eq!(redis_command(redis.port, &["EXISTS", &lock]), ":0");
    assert_eq!(redis_command(redis.port, &["EXISTS", &format!("ptc-brake:prediction:{}", prepared.key())]), ":1");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_shared_entry_expires_locally_when_it_expires_in_redis() {
    let redis = RedisServer::start();
    let with_ttl = |url: String| {
        move |s: &mut ptc_brake::service::Settings| {
            s.cache.redis_url = url;
            s.cache.ttl_s = 2;
        }
    };
    let a = spawn_app_with(with_ttl(redis.url())).await;
    let b = spawn_app_with(with_ttl(redis.url())).await;
    assert_eq!(predict(&a, &notch_request()).await.1, "miss");
    tokio::time::sleep(Duration::from_millis(1200)).await;
    // B fetches it with about 0.8 s left of its 2 s, and keeps it no longer than that.
    assert_eq!(predict(&b, &notch_request()).await.1, "shared-hit");
    assert_eq!(predict(&b, &notch_request()).await.1, "local-hit");
    tokio::time::sleep(Duration::from_millis(1100)).await;
    assert_eq!(predict(&b, &notch_request()).await.1, "miss", "expired 2 s after its simulation, here too");
}
