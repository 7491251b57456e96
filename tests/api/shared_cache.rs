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

/// The value stored under `key` (RESP bulk reply read whole; empty if there is none).
fn redis_get(port: u16, key: &str) -> Vec<u8> {
    let mut s = TcpStream::connect(("127.0.0.1", port)).expect("connect to redis");
    s.write_all(format!("*2\r\n$3\r\nGET\r\n${}\r\n{key}\r\n", key.len()).as_bytes()).expect("write");
    let _ = s.set_read_timeout(Some(Duration::from_secs(2)));
    let mut reply = Vec::new();
    let mut buf = [0u8; 65536];
    loop {
        let n = s.read(&mut buf).expect("read");
        assert!(n > 0, "redis closed the connection");
        reply.extend_from_slice(&buf[..n]);
        let Some(eol) = reply.windows(2).position(|w| w == b"\r\n") else { continue };
        let len: i64 = std::str::from_utf8(&reply[1..eol]).expect("length").parse().expect("length");
        if len < 0 {
            return Vec::new();
        }
        let len = usize::try_from(len).expect("length");
        if reply.len() >= eol + 2 + len + 2 {
            return reply[eol + 2..eol + 2 + len].to_vec();
        }
    }
}

/// Stores `value` under `key` as it is (an attacker with write access to Redis).
fn redis_set(port: u16, key: &str, value: &[u8]) {
    let mut s = TcpStream::connect(("127.0.0.1", port)).expect("connect to redis");
    let mut cmd = format!("*5\r\n$3\r\nSET\r\n${}\r\n{key}\r\n${}\r\n", key.len(), value.len()).into_bytes();
    cmd.extend_from_slice(value);
    cmd.extend_from_slice(b"\r\n$2\r\nPX\r\n$7\r\n3600000\r\n");
    s.write_all(&cmd).expect("write");
    let _ = s.set_read_timeout(Some(Duration::from_secs(2)));
    let mut buf = [0u8; 5];
    s.read_exact(&mut buf).expect("read");
    assert_eq!(&buf, b"+OK\r\n");
}

/// The sum of a counter's series whose labels contain `labels` in this process's /metrics.
async fn counter(app: &TestApp, name: &str, labels: &str) -> f64 {
    let (_, text) = app.get_text("/metrics").await;
    text.lines()
        .filter(|l| l.starts_with(name) && l.contains(labels))
        .filter_map(|l| l.rsplit(' ').next()?.parse::<f64>().ok())
        .sum()
}

const HMAC_KEY: &str = "a test secret shared by the replicas, 32+ bytes";

async fn keyed_replica(redis: &RedisServer, key: &str) -> TestApp {
    let (url, key) = (redis.url(), key.to_string());
    spawn_app_with(move |s| {
        s.cache.redis_url = url;
        s.cache.redis_hmac_key = ptc_brake::service::configuration::Secret::new(key);
    })
    .await
}

/// The cache key of a request and a forged prediction for it: the train "stops" in 1 m.
fn forgery(request: &Value, truth: &Value) -> (ptc_brake::service::cache::CacheKey, Vec<u8>) {
    let r: ptc_brake::api::PredictRequest = serde_json::from_value(request.clone()).expect("request");
    let key = ptc_brake::service::cache::CacheKey::of(&r.into_scenario().expect("valid"));
    let mut p: ptc_brake::engine::Prediction = serde_json::from_value(truth.clone()).expect("a prediction");
    p.stopping_distance_m = Some(1.0);
    (key, serde_json::to_vec(&p).expect("JSON"))
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_poisoned_entry_is_a_miss_and_the_true_answer_is_served() {
    use ptc_brake::service::cache::shared::Entry;
    let redis = RedisServer::start();
    let a = keyed_replica(&redis, HMAC_KEY).await;
    assert_eq!(a.get("/readyz").await.body["shared_cache_integrity"], "hmac");
    let (truth, source) = predict(&a, &notch_request()).await;
    assert_eq!(source, "miss");
    let (key, forged) = forgery(&notch_request(), &truth);
    let entry = format!("ptc-brake:prediction:{}", key.digest());
    assert_eq!(key.digest().len(), 64, "keyed by a digest, not by the question's text");
    assert!(!redis_get(redis.port, &entry).is_empty(), "A stored its answer under the digest");
    let before = counter(&a, "ptc_brake_cache_shared_rejected_total", "reason=\"hmac\"").await;
    // Forged without the key, then under another key: each a miss on a fresh replica, which
    // simulates and serves the true answer.
    for attacker_key in [None, Some(b"an attacker's own key of 32 bytes".as_slice())] {
        redis_set(redis.port, &entry, &Entry::seal(attacker_key, &key, &forged).expect("sealed"));
        let b = keyed_replica(&redis, HMAC_KEY).await;
        let (answer, source) = predict(&b, &notch_request()).await;
        assert_eq!(source, "miss", "a forged entry is not believed");
        assert_eq!(numbers(&answer), numbers(&truth));
        assert_eq!(b.simulations(), 1);
    }
    let after = counter(&a, "ptc_brake_cache_shared_rejected_total", "reason=\"hmac\"").await;
    assert!(after >= before + 2.0, "counted: {before} then {after}");
    // The miss wrote the true answer back over the forgery: a third replica shares it.
    let c = keyed_replica(&redis, HMAC_KEY).await;
    let (answer, source) = predict(&c, &notch_request()).await;
    assert_eq!((source.as_str(), numbers(&answer)), ("shared-hit", numbers(&truth)));
    // A genuine entry (right key) for another question, copied under this one's key.
    let mut other = notch_request();
    other["initial_speed_kmh"] = json!(61);
    let (other_answer, _) = predict(&a, &other).await;
    let (other_key, _) = forgery(&other, &other_answer);
    let genuine = redis_get(redis.port, &format!("ptc-brake:prediction:{}", other_key.digest()));
    redis_set(redis.port, &entry, &genuine);
    let d = keyed_replica(&redis, HMAC_KEY).await;
    let (answer, source) = predict(&d, &notch_request()).await;
    assert_eq!((source.as_str(), numbers(&answer)), ("miss", numbers(&truth)), "another question's answer");
    assert!(counter(&d, "ptc_brake_cache_shared_rejected_total", "reason=\"question\"").await >= 1.0);
    // A value far beyond redis_max_value_kib (1 MiB): read no further than the bound, a miss.
    redis_set(redis.port, &entry, &vec![b'x'; 3 << 20]);
    let e = keyed_replica(&redis, HMAC_KEY).await;
    let t0 = Instant::now();
    let (answer, source) = predict(&e, &notch_request()).await;
    // Generous for a loaded 2-core machine: the 3-car simulation and a 1 MiB read on loopback.
    assert!(t0.elapsed() < Duration::from_millis(1500), "took {:?}", t0.elapsed());
    assert_eq!((source.as_str(), numbers(&answer)), ("miss", numbers(&truth)));
    assert!(counter(&e, "ptc_brake_cache_shared_rejected_total", "reason=\"too_large\"").await >= 1.0);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn without_a_key_the_shared_cache_is_trusted_and_readyz_says_so() {
    use ptc_brake::service::cache::shared::Entry;
    let redis = RedisServer::start();
    let a = replica(&redis).await;
    assert_eq!(a.get("/readyz").await.body["shared_cache_integrity"], "trusted");
    let (truth, _) = predict(&a, &notch_request()).await;
    let (key, forged) = forgery(&notch_request(), &truth);
    let entry = format!("ptc-brake:prediction:{}", key.digest());
    // The question and model version are still checked: an entry of another version is a miss.
    let sealed = Entry::seal(None, &key, &forged).expect("sealed");
    let old = String::from_utf8(sealed.clone()).expect("text").replacen(ptc_brake::engine::MODEL_VERSION, "m0", 1);
    redis_set(redis.port, &entry, old.as_bytes());
    let b = replica(&redis).await;
    assert_eq!(predict(&b, &notch_request()).await.1, "miss");
    // But a well-formed forgery is believed: that is what "trusted" means (docs/deploy.md).
    redis_set(redis.port, &entry, &sealed);
    let c = replica(&redis).await;
    let (answer, source) = predict(&c, &notch_request()).await;
    assert_eq!((source.as_str(), answer["stopping_distance_m"].as_f64()), ("shared-hit", Some(1.0)));
    assert_eq!(spawn_app_with(|_| {}).await.get("/readyz").await.body["shared_cache_integrity"], "off");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_lock_is_not_released_into_a_redis_that_just_failed() {
    use ptc_brake::service::cache::shared::{Claim, SharedCache};
    let mut redis = RedisServer::start();
    let mut settings = ptc_brake::service::Settings::defaults().expect("defaults");
    settings.cache.redis_url = redis.url();
    let shared = SharedCache::new(&settings.cache).expect("client");
    let request: ptc_brake::api::PredictRequest = serde_json::from_value(notch_request()).expect("request");
    let scenario = request.into_scenario().expect("valid");
    let key = ptc_brake::service::cache::CacheKey::of(&scenario);
    let prediction =
        ptc_brake::engine::predict(&scenario, &ptc_brake::engine::Budget::unlimited()).expect("the notch case stops");
    let Claim::Owner(lock) = shared.claim(&key).await else { panic!("a free key: this replica takes its lock") };
    redis.signal("-STOP");
    // The store waits out redis_timeout_ms (100 ms) and marks Redis unavailable ...
    shared.store(&key, &prediction).await;
    assert!(!shared.up());
    // ... so the release does not wait for it again (the lock lapses in redis_lock_ms). A call
    // that waited would take at least the 100 ms timeout, which tokio never cuts short.
    let t0 = Instant::now();
    lock.release().await;
    assert!(t0.elapsed() < Duration::from_millis(100), "release waited {:?}", t0.elapsed());
    redis.signal("-CONT");
    redis.stop();
}

/// A "Redis" that answers every command with a 1 GiB bulk reply and streams it until the client
/// hangs up; it counts what it managed to write. Not a redis-server: what a hostile or broken
/// peer on that port can send whatever it is asked (GETRANGE's range ignored).
struct HugeReplies {
    port: u16,
    written: std::sync::Arc<std::sync::atomic::AtomicU64>,
}

impl HugeReplies {
    fn start() -> Self {
        use std::sync::atomic::Ordering;
        let listener = TcpListener::bind("127.0.0.1:0").expect("bind");
        let port = listener.local_addr().expect("address").port();
        let written = std::sync::Arc::new(std::sync::atomic::AtomicU64::new(0));
        let count = written.clone();
        std::thread::spawn(move || {
            for stream in listener.incoming().flatten() {
                let count = count.clone();
                std::thread::spawn(move || {
                    let mut s = stream;
                    let mut buf = [0u8; 4096];
                    // Whatever the command, once it has arrived.
                    if s.read(&mut buf).unwrap_or(0) == 0 {
                        return;
                    }
                    if s.write_all(b"$1073741824\r\n").is_err() {
                        return;
                    }
                    let chunk = vec![b'x'; 64 * 1024];
                    while s.write_all(&chunk).is_ok() {
                        count.fetch_add(chunk.len() as u64, Ordering::Relaxed);
                        if count.load(Ordering::Relaxed) > 1 << 30 {
                            return;
                        }
                    }
                });
            }
        });
        Self { port, written }
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_peer_streaming_a_huge_reply_is_cut_off_at_its_header() {
    let fake = HugeReplies::start();
    let url = format!("redis://127.0.0.1:{}", fake.port);
    let app = spawn_app_with(move |s| {
        s.cache.redis_url = url;
        s.cache.redis_retry_ms = 100;
    })
    .await;
    // Each request answers 200 from its own simulation, fast: the reply is refused at its
    // length header, not buffered until the timeout.
    for speed in [50.0, 52.0, 54.0] {
        let t0 = Instant::now();
        assert_eq!(answers_fast(&app, speed).await, "miss");
        assert!(t0.elapsed() < Duration::from_millis(1500), "{:?}", t0.elapsed());
        tokio::time::sleep(Duration::from_millis(150)).await;
    }
    // What the peer could push before the service hung up is what the kernel's socket buffers
    // took, not the gigabyte it announced (measured: 0.3 MB on loopback).
    let written = fake.written.load(std::sync::atomic::Ordering::Relaxed);
    println!("the peer wrote {written} bytes before the service hung up");
    assert!(written < 64 << 20, "the peer wrote {written} bytes before the service hung up");
}
