//! `GET /dashboard` in a real browser: Debian's headless chromium, driven over WebDriver by
//! chromedriver, both started here on free loopback ports and stopped at the end. The WebDriver
//! protocol is plain JSON over HTTP, so the test speaks it with the `reqwest` client the API
//! tests already use rather than a WebDriver crate.
//!
//! The screenshot goes to `docs/figures/dashboard.png` when `PTC_SAVE_SCREENSHOT=1`, else to a
//! temporary directory (its path is printed).
#![forbid(unsafe_code)]

#[path = "api/helpers.rs"]
#[allow(dead_code)]
mod helpers;

use helpers::{spawn_app, TestApp};
use serde_json::{json, Value};
use std::net::TcpListener;
use std::os::unix::process::CommandExt;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::Arc;
use std::time::{Duration, Instant};

/// Every wait is bounded by this: generous for a loaded 2-core machine.
const DEADLINE: Duration = Duration::from_secs(40);

fn on_path(name: &str) -> Option<PathBuf> {
    let path = std::env::var_os("PATH")?;
    std::env::split_paths(&path).map(|d| d.join(name)).find(|p| p.is_file())
}

fn free_port() -> u16 {
    let l = TcpListener::bind("127.0.0.1:0").expect("bind a loopback port");
    l.local_addr().expect("local address").port()
}

/// chromedriver in its own process group (its browser inherits the group), killed with it.
struct Driver {
    child: Child,
    base: String,
    http: reqwest::Client,
    dir: PathBuf,
}

impl Drop for Driver {
    fn drop(&mut self) {
        let group = format!("-{}", self.child.id());
        let _ = Command::new("kill").args(["-KILL", "--", &group]).stderr(Stdio::null()).status();
        let _ = self.child.kill();
        let _ = self.child.wait();
        let _ = std::fs::remove_dir_all(self.dir.join("profile"));
    }
}

impl Driver {
    /// Starts chromedriver; returns it with the chromium binary it is to drive.
    async fn start(dir: &Path) -> (Driver, PathBuf) {
        let (Some(chromium), Some(chromedriver)) = (on_path("chromium"), on_path("chromedriver")) else {
            panic!(
                "the dashboard test needs Debian's chromium and chromedriver on PATH; run scripts/test, \
                 which installs the chromium and chromium-driver packages when they are missing"
            );
        };
        let port = free_port();
        let log = std::fs::File::create(dir.join("chromedriver.log")).expect("chromedriver log file");
        let child = Command::new(&chromedriver)
            .arg(format!("--port={port}"))
            .stdout(Stdio::null())
            .stderr(log)
            .process_group(0)
            .spawn()
            .unwrap_or_else(|e| panic!("starting {}: {e}", chromedriver.display()));
        let driver = Driver {
            child,
            base: format!("http://127.0.0.1:{port}"),
            http: reqwest::Client::builder().timeout(Duration::from_secs(60)).build().expect("client"),
            dir: dir.to_path_buf(),
        };
        let t0 = Instant::now();
        loop {
            let ready = async {
                driver.http.get(format!("{}/status", driver.base)).send().await.ok()?.json::<Value>().await.ok()
            }
            .await
            .is_some_and(|v| v["value"]["ready"] == true);
            if ready {
                break;
            }
            assert!(t0.elapsed() < DEADLINE, "chromedriver did not answer on port {port} (see {})", dir.display());
            tokio::time::sleep(Duration::from_millis(50)).await;
        }
        (driver, chromium)
    }

    async fn session(&self, chromium: &Path) -> Session {
        let profile = self.dir.join("profile");
        let args = [
            "--headless",
            "--no-sandbox",
            "--disable-gpu",
            "--disable-quic",
            "--no-first-run",
            "--disable-background-networking",
            "--disable-component-update",
            "--disable-sync",
            "--disable-dev-shm-usage",
            "--window-size=1280,800",
        ]
        .iter()
        .map(|s| s.to_string())
        .chain([format!("--user-data-dir={}", profile.display())])
        .collect::<Vec<_>>();
        let caps = json!({"capabilities": {"alwaysMatch": {
            "browserName": "chrome",
            "goog:chromeOptions": {"binary": chromium, "args": args},
        }}});
        let r = self.http.post(format!("{}/session", self.base)).json(&caps).send().await.expect("new session");
        let v: Value = r.json().await.expect("session JSON");
        let id = v["value"]["sessionId"]
            .as_str()
            .unwrap_or_else(|| panic!("no session (see {}/chromedriver.log): {v}", self.dir.display()))
            .to_string();
        Session { http: self.http.clone(), base: format!("{}/session/{id}", self.base) }
    }
}

/// One WebDriver session.
#[derive(Clone)]
struct Session {
    http: reqwest::Client,
    base: String,
}

impl Session {
    async fn send(&self, method: reqwest::Method, path: &str, body: Option<Value>) -> Value {
        let mut req = self.http.request(method.clone(), format!("{}{path}", self.base));
        if let Some(b) = body {
            req = req.json(&b);
        }
        let r = req.send().await.unwrap_or_else(|e| panic!("{method} {path}: {e}"));
        let status = r.status();
        let v: Value = r.json().await.unwrap_or_else(|e| panic!("{method} {path}: body: {e}"));
        assert!(status.is_success(), "{method} {path}: {status} {v}");
        v["value"].clone()
    }

    async fn post(&self, path: &str, body: Value) -> Value {
        self.send(reqwest::Method::POST, path, Some(body)).await
    }

    /// Runs `script` (a function body) in the page and returns its value.
    async fn js(&self, script: &str) -> Value {
        self.post("/execute/sync", json!({"script": script, "args": []})).await
    }

    async fn element(&self, css: &str) -> String {
        let v = self.post("/element", json!({"using": "css selector", "value": css})).await;
        v["element-6066-11e4-a52e-4f735466cecf"].as_str().unwrap_or_else(|| panic!("no element {css}: {v}")).to_string()
    }

    /// Clears an input and types `text` into it, as a person at the keyboard would.
    async fn type_into(&self, css: &str, text: &str) {
        let id = self.element(css).await;
        self.post(&format!("/element/{id}/clear"), json!({})).await;
        self.post(&format!("/element/{id}/value"), json!({"text": text})).await;
    }

    async fn click(&self, css: &str) {
        let id = self.element(css).await;
        self.post(&format!("/element/{id}/click"), json!({})).await;
    }

    /// Polls `condition` (a JS expression) until it is true.
    async fn wait_for(&self, what: &str, condition: &str) {
        let t0 = Instant::now();
        loop {
            if self.js(&format!("return Boolean({condition});")).await == true {
                return;
            }
            let errors = self.js("return window.__dashboardErrors || ['the error collector did not run'];").await;
            assert!(t0.elapsed() < DEADLINE, "timed out waiting for {what}; page errors: {errors}");
            tokio::time::sleep(Duration::from_millis(100)).await;
        }
    }

    async fn screenshot(&self, path: &Path) {
        let v = self.send(reqwest::Method::GET, "/screenshot", None).await;
        let png = base64_decode(v.as_str().expect("screenshot is base64"));
        assert!(png.starts_with(b"\x89PNG"), "the screenshot is a PNG");
        if let Some(dir) = path.parent() {
            std::fs::create_dir_all(dir).expect("screenshot directory");
        }
        std::fs::write(path, png).expect("write screenshot");
        println!("screenshot: {}", path.display());
    }

    async fn close(&self) {
        let _ = self.http.delete(&self.base).send().await;
    }
}

fn base64_decode(s: &str) -> Vec<u8> {
    let value = |c: u8| match c {
        b'A'..=b'Z' => Some(c - b'A'),
        b'a'..=b'z' => Some(c - b'a' + 26),
        b'0'..=b'9' => Some(c - b'0' + 52),
        b'+' => Some(62),
        b'/' => Some(63),
        _ => None,
    };
    let digits: Vec<u8> = s.bytes().filter_map(value).collect();
    let mut out = Vec::with_capacity(digits.len() * 3 / 4);
    for chunk in digits.chunks(4) {
        let n = chunk.iter().enumerate().fold(0u32, |acc, (i, &d)| acc | (u32::from(d) << (18 - 6 * i)));
        let bytes = n.to_be_bytes();
        out.extend_from_slice(&bytes[1..chunk.len()]);
    }
    out
}

/// What the page shows: the line settings and, card by card, its inputs, its numbers and what
/// its charts hold.
const READ_PAGE: &str = r#"
const value = el => el.type === 'checkbox' ? el.checked : el.value;
return {
  round: Number(document.body.dataset.round),
  state: document.body.dataset.state,
  errors: window.__dashboardErrors,
  line: {
    margin: Number(document.getElementById('safety-margin').value),
    target: Number(document.getElementById('line-target').value),
    confidence: Number(document.getElementById('confidence').value),
    grade: document.getElementById('grade-profile').value,
    mode: document.getElementById('refresh-mode').value,
    sd: Object.fromEntries(Array.from(document.querySelectorAll('input[data-sd]')).map(i => [i.dataset.sd, Number(i.value)])),
  },
  trains: Array.from(document.querySelectorAll('#trains > li')).map(li => {
    const inputs = Object.fromEntries(Array.from(li.querySelectorAll('[data-key]')).map(i => [i.dataset.key, value(i)]));
    const dd = c => li.querySelector('.' + c);
    const chart = c => {
      const u = li.querySelector('.' + c)._u;
      return u ? { x: u.data[0].length, series: u.series.length, canvas: Boolean(li.querySelector('.' + c + ' canvas')),
                   defined: u.data.slice(1).map(s => s.filter(v => v !== null && v !== undefined).length) } : null;
    };
    return {
      inputs, front_m: li.dataset.frontM === undefined ? null : Number(li.dataset.frontM),
      stop_value: dd('stop-m').dataset.value || null, stop_text: dd('stop-m').textContent,
      p95_value: dd('p95-m').dataset.value || null, p95_text: dd('p95-m').textContent,
      spacing_status: dd('spacing').dataset.status || null, margin_value: dd('spacing').dataset.value || null,
      enforcement_status: dd('enforcement').dataset.status || null, enforcement_value: dd('enforcement').dataset.value || null,
      warning_value: dd('enforcement').dataset.warning || null, enforcement_text: dd('enforcement').textContent,
      slides: Number(dd('runs').dataset.slides), runs: dd('runs').textContent,
      summary: li.querySelector('.consist-summary').textContent,
      card_status: li.dataset.status, badge: li.querySelector('.badge').textContent, verdict: li.querySelector('.verdict').textContent,
      speed: chart('speed-chart'), cylinder: chart('cylinder-chart'), coupler: chart('coupler-chart'), histogram: chart('histogram-chart'),
      cylinder_vehicles: li.querySelector('.cylinder-chart').dataset.vehicles || null,
      timing_ms: JSON.parse(li.querySelector('.timing').dataset.ms || '{}'),
    };
  }),
  line_labels: Array.from(document.querySelectorAll('#line-plot text')).map(t => t.textContent),
  line_bodies: Array.from(document.querySelectorAll('#line-plot g.train-shape rect.body'))
    .map(r => [Number(r.getAttribute('x')), Number(r.getAttribute('width'))]),
  header: document.getElementById('service-status').textContent,
  round_ms: Number(document.getElementById('service-status').dataset.lastRoundMs),
  foreign: performance.getEntriesByType('resource').map(e => e.name).filter(n => !n.startsWith(location.origin)),
  viewport: [window.innerWidth, window.innerHeight],
};
"#;

/// A number from the DOM (a string) or from JSON.
fn number(v: &Value) -> f64 {
    v.as_f64().or_else(|| v.as_str().and_then(|s| s.parse().ok())).unwrap_or_else(|| panic!("not a number: {v}"))
}

/// The PredictRequest the page should send for card `index` with its front at `front_m` on
/// the line, rebuilt here from what the dispatcher typed (the card's inputs and the line
/// settings), not from the page's code.
fn request_of(t: &Value, index: usize, front_m: f64, line: &Value) -> Value {
    let i = &t["inputs"];
    let n = |k: &str| number(&i[k]);
    let count = |k: &str| n(k) as u64;
    let car = i["car"].as_str().expect("car type");
    let mut consist = vec![json!({"preset": i["loco"], "count": count("head")})];
    // Loaded cars, then empties; remote units after half the cars (rounded up) or at the rear.
    let mut blocks = Vec::new();
    if count("loaded") > 0 {
        let mut e = json!({"preset": format!("{car}_loaded")});
        if i["gross"] != "" {
            e["gross_t"] = json!(n("gross"));
        }
        blocks.push((e, count("loaded")));
    }
    if count("empty") > 0 {
        blocks.push((json!({"preset": format!("{car}_empty")}), count("empty")));
    }
    let with_count = |e: &Value, c: u64| {
        let mut e = e.clone();
        e["count"] = json!(c);
        e
    };
    let remote = json!({"preset": i["loco"], "count": count("remote")});
    let cars = count("loaded") + count("empty");
    if count("remote") > 0 && i["dp"] == "middle" && cars > 1 {
        let mut before = cars.div_ceil(2);
        let mut after = Vec::new();
        for (e, c) in &blocks {
            let here = (*c).min(before);
            if here > 0 {
                consist.push(with_count(e, here));
            }
            if c - here > 0 {
                after.push(with_count(e, c - here));
            }
            before -= here;
        }
        consist.push(remote);
        consist.extend(after);
    } else {
        consist.extend(blocks.iter().map(|(e, c)| with_count(e, *c)));
        if count("remote") > 0 {
            consist.push(remote);
        }
    }
    let mut braking = json!({});
    if i["air"] != "none" {
        braking["pneumatic"] = json!({"application": i["air"]});
        if i["ecp"] == true {
            braking["pneumatic"]["ecp"] = json!(true);
        }
    }
    match i["dynamic"].as_str().expect("dynamic brake") {
        "off" => braking["dynamic_brake"] = json!(false),
        control => {
            braking["dynamic_brake"] = json!(true);
            braking["control"] = match control {
                "mrac" => json!({"mrac": {}}),
                "pid" => json!({"pid": {}}),
                notch => json!({"notch": notch.trim_start_matches("notch").parse::<u8>().expect("notchN")}),
            };
        }
    }
    let mut uncertainty = line["sd"].clone();
    uncertainty["seed"] = json!(index + 1);
    uncertainty["confidence"] = json!([line["confidence"]]);
    uncertainty["return_samples"] = json!(true);
    let mut output = json!({"trace": true});
    // What the page's "quick" option says it asks for.
    if line["mode"] == "quick" {
        uncertainty["samples"] = json!(100);
        output["trace_interval_s"] = json!(1.0);
    }
    let mut req = json!({"consist": consist, "initial_speed_kmh": n("speed"), "adhesion": {"constant": n("mu")},
                         "braking": braking, "uncertainty": uncertainty, "output": output});
    let grade: Vec<Value> = line["grade"]
        .as_str()
        .expect("grade")
        .lines()
        .filter(|l| !l.trim().is_empty())
        .map(|l| {
            let row: Vec<f64> = l.split_whitespace().map(|x| x.parse().expect("grade row")).collect();
            json!([row[0] - front_m, row[1]])
        })
        .collect();
    if !grade.is_empty() {
        req["track"] = json!({"gradient_permille": grade});
    }
    req
}

fn severity(status: &Value) -> usize {
    match status.as_str().unwrap_or_default() {
        "clear" => 0,
        "caution" | "warning" => 1,
        _ => 2,
    }
}

/// Each card's numbers, verdict and charts against direct /predict, /spacing and /enforcement
/// calls with the requests rebuilt from its inputs; returns the predictions.
async fn check_against_api(app: &TestApp, page: &Value) -> Vec<Value> {
    let line = &page["line"];
    let confidence = line["confidence"].as_f64().expect("confidence");
    let trains = page["trains"].as_array().expect("trains");
    let mut requests: Vec<Value> = Vec::new();
    let mut predictions: Vec<Value> = Vec::new();
    let mut front = 0.0;
    for (i, t) in trains.iter().enumerate() {
        let name = &t["inputs"]["name"];
        if i > 0 {
            // Behind the rear of the train ahead (its length the service's) by the card's gap.
            front =
                front - predictions[i - 1]["train_length_m"].as_f64().expect("length") - number(&t["inputs"]["gap"]);
        }
        assert_eq!(t["front_m"].as_f64(), Some(front), "train {i} ({name}): its front on the line");
        let req = request_of(t, i, front, line);
        let p = app.predict(&req).await;
        let stop = p["stopping_distance_m"].as_f64().expect("the demo trains stop");
        assert_eq!(number(&t["stop_value"]), stop, "train {i} ({name}): the DOM against /predict");
        assert!(
            t["stop_text"].as_str().is_some_and(|s| s.starts_with(&format!("{stop:.1} m"))),
            "train {i}: the number shown: {}",
            t["stop_text"]
        );
        let q = p["distribution"]["quantiles"]
            .as_array()
            .and_then(|qs| qs.iter().find(|q| q["p"].as_f64() == Some(confidence)).cloned())
            .unwrap_or_else(|| panic!("train {i}: no quantile at {confidence}: {}", p["distribution"]));
        assert_eq!(number(&t["p95_value"]), number(&q["stopping_distance_m"]), "train {i}: the quantile");
        let length = p["train_length_m"].as_f64().expect("length");
        assert!(t["summary"].as_str().is_some_and(|s| s.contains(&format!("{length:.0} m"))), "{}", t["summary"]);

        let gap = if i == 0 { line["target"].clone() } else { json!(number(&t["inputs"]["gap"])) };
        let mut body =
            json!({"follower": req, "gap_m": gap, "safety_margin_m": line["margin"], "confidence": confidence});
        if i > 0 {
            body["leader"] = requests[i - 1].clone();
        }
        let s = app.post("/spacing", &body).await;
        assert_eq!(s.status, 200, "{}", s.body);
        assert_eq!(t["spacing_status"], s.body["status"], "train {i} ({name}): spacing status");
        assert_eq!(number(&t["margin_value"]), number(&s.body["margin_m"]), "train {i}: margin");

        let mut train = req.clone();
        train.as_object_mut().expect("object").remove("output");
        train["uncertainty"].as_object_mut().expect("object").remove("return_samples");
        let body = json!({"train": train, "target": {"distance_m": gap, "speed_kmh": 0}, "confidence": confidence});
        let e = app.post("/enforcement", &body).await;
        assert_eq!(e.status, 200, "{}", e.body);
        assert_eq!(t["enforcement_status"], e.body["status"], "train {i} ({name}): enforcement status");
        assert_eq!(
            number(&t["enforcement_value"]),
            number(&e.body["enforcement_distance_m"]),
            "train {i}: enforcement point"
        );
        assert_eq!(number(&t["warning_value"]), number(&e.body["warning_distance_m"]), "train {i}: warning point");
        if e.body["curve"].as_array().is_some_and(|c| !c.is_empty()) {
            assert_eq!(
                t["speed"]["series"], 3,
                "train {i}: x, the train braking now and the braking curve: {}",
                t["speed"]
            );
        }

        // One verdict: the stricter of the two, and never clear beside a slide.
        let (sev_s, sev_e) = (severity(&s.body["status"]), severity(&e.body["status"]));
        let slid = p["wheel_lockup"] == true
            || p["distribution"]["lockup_samples"].as_u64().unwrap_or(0) > 0
            || q["wheel_lockup"] == true
            || s.body["wheel_lockup"] == true
            || e.body["wheel_lockup"] == true;
        let worst = sev_s.max(sev_e).max(usize::from(slid));
        assert_eq!(t["card_status"], ["clear", "caution", "violation"][worst], "train {i} ({name}): {t}");
        let verdict = t["verdict"].as_str().unwrap_or_default();
        if sev_s != sev_e {
            let governs = if sev_e > sev_s { "enforcement governs" } else { "spacing governs" };
            assert!(verdict.starts_with(governs), "train {i}: which governs and why: {verdict}");
        }
        if slid {
            assert!(t["badge"].as_str().is_some_and(|b| b.contains("slide")), "train {i}: the slide on the badge: {t}");
            assert!(t["slides"].as_u64() > Some(0) && verdict.contains("slid"), "train {i}: {t}");
        } else {
            assert_eq!(t["slides"], 0, "train {i}: no slide shown: {}", t["runs"]);
        }

        // The charts hold the answer's data.
        let samples = p["trace"]["time_s"].as_array().map_or(0, Vec::len);
        assert!(
            t["speed"]["defined"][0].as_u64().is_some_and(|n| n > 1 && n <= samples as u64),
            "train {i}: {}",
            t["speed"]
        );
        let couplers = p["coupler_envelope"].as_array().map_or(0, Vec::len);
        assert_eq!(t["coupler"]["x"], couplers, "train {i}: one bar pair per coupler");
        let bins = p["distribution"]["histogram"]["counts"].as_array().map_or(0, Vec::len);
        assert_eq!(t["histogram"]["x"], bins, "train {i}: one bar per bin");
        if let Some(cylinders) = p["trace"]["cylinder_kpa"].as_array() {
            assert_eq!(t["cylinder"]["canvas"], true, "train {i}: the cylinder-pressure plot is drawn");
            assert_eq!(t["cylinder"]["x"], samples, "train {i}: every trace sample");
            assert!(t["cylinder"]["series"].as_u64() >= Some(3), "train {i}: several vehicles: {}", t["cylinder"]);
            assert_eq!(number(&t["cylinder_vehicles"]), cylinders[0].as_array().map_or(0, Vec::len) as f64);
        } else {
            assert_eq!(t["cylinder"], Value::Null, "train {i}: no cylinder plot without the air brake");
        }
        requests.push(req);
        predictions.push(p);
    }
    predictions
}

/// Each card's answer times (ms), as the page measured them.
fn print_timings(page: &Value) {
    for (i, t) in page["trains"].as_array().into_iter().flatten().enumerate() {
        println!("  train {}: {}", i + 1, t["timing_ms"]);
    }
}

/// Selects `value` in the `<select>` at `css`, by clicking its option.
async fn select(session: &Session, css: &str, value: &str) {
    session.click(&format!("{css} option[value=\"{value}\"]")).await;
}

async fn round_of(session: &Session) -> u64 {
    session.js("return Number(document.body.dataset.round);").await.as_u64().expect("round")
}

async fn wait_round_after(session: &Session, what: &str, round: u64) {
    session
        .wait_for(
            what,
            &format!("Number(document.body.dataset.round) > {round} && document.body.dataset.state === 'ready'"),
        )
        .await;
}

/// Types a 3 + 100-car air-braked train into the first card, as a dispatcher would.
async fn enter_long_train(session: &Session, loaded: &str) {
    let card = "#trains > li:nth-child(1)";
    select(session, &format!("{card} [data-key=loco]"), "locomotive_es44ac").await;
    session.type_into(&format!("{card} [data-key=head]"), "3").await;
    session.type_into(&format!("{card} [data-key=remote]"), "0").await;
    select(session, &format!("{card} [data-key=car]"), "covered_hopper").await;
    session.type_into(&format!("{card} [data-key=gross]"), "").await;
    session.type_into(&format!("{card} [data-key=loaded]"), loaded).await;
    session.type_into(&format!("{card} [data-key=empty]"), "0").await;
    select(session, &format!("{card} [data-key=air]"), "full_service").await;
    select(session, &format!("{card} [data-key=dynamic]"), "off").await;
    session.type_into(&format!("{card} [data-key=mu]"), "0.18").await;
    session.type_into(&format!("{card} [data-key=speed]"), "75\u{E007}").await;
}

async fn exercise(app: Arc<TestApp>, session: Session, shots: PathBuf) {
    session.post("/url", json!({"url": app.url("/dashboard")})).await;
    // The window's size includes the browser's own frame: size it for a 1280×800 viewport.
    let frame =
        session.js("return [window.outerWidth - window.innerWidth, window.outerHeight - window.innerHeight];").await;
    let extra = |i: usize| frame[i].as_i64().unwrap_or(0);
    session.post("/window/rect", json!({"width": 1280 + extra(0), "height": 800 + extra(1)})).await;
    session.wait_for("a 1280×800 viewport", "window.innerWidth === 1280 && window.innerHeight === 800").await;
    session.wait_for("the first round", "Number(document.body.dataset.round) >= 1").await;
    let page = session.js(READ_PAGE).await;
    assert_eq!(page["viewport"], json!([1280, 800]), "the window is 1280×800");
    let trains = page["trains"].as_array().expect("trains").clone();
    assert!(trains.len() >= 3, "the demo line has several trains: {page}");
    assert_eq!(page["foreign"], json!([]), "nothing loaded from elsewhere");
    println!("first round of the demo line, as the page timed it: {} ms", page["round_ms"]);
    print_timings(&page);
    let predictions = check_against_api(&app, &page).await;
    // A sliding train shows its slide (the demo has one), and no card is clear beside a slide.
    assert!(predictions.iter().any(|p| p["wheel_lockup"] == true), "the demo line has a train that slides");
    for t in &trains {
        assert!(t["slides"] == 0 || t["card_status"] != "clear", "clear beside a slide: {t}");
    }
    // The line: every train at its real length, and the target.
    let labels = page["line_labels"].to_string();
    for p in &predictions {
        assert!(labels.contains(&format!("{:.0} m", number(&p["train_length_m"]))), "{labels}");
    }
    assert!(labels.contains("stop target"), "{labels}");
    // To scale: one metre is as wide for every train's body and every gap between them.
    let bodies = page["line_bodies"].as_array().expect("bodies");
    assert_eq!(bodies.len(), predictions.len(), "one body per train");
    let scale = number(&bodies[0][1]) / number(&predictions[0]["train_length_m"]);
    for (i, (b, p)) in bodies.iter().zip(&predictions).enumerate() {
        let width = number(&b[1]) / number(&p["train_length_m"]);
        assert!((width / scale - 1.0).abs() < 1e-9, "train {i}: {width} px/m against {scale}");
        if i > 0 {
            let gap_px = number(&bodies[i - 1][0]) - number(&b[0]) - number(&b[1]);
            let gap_m = number(&trains[i]["inputs"]["gap"]);
            assert!((gap_px / (gap_m * scale) - 1.0).abs() < 1e-9, "train {i}: the gap at scale");
        }
    }
    // The model version in the header (and so in the screenshot) is the service's.
    let health = app.get("/healthz").await;
    let version = health.body["model_version"].as_str().expect("model version");
    assert!(page["header"].as_str().is_some_and(|h| h.contains(version)), "{} against {version}", page["header"]);

    // The inputs' bounds are the service's, read from its OpenAPI document (api::bounds).
    let b = ptc_brake::api::bounds::INITIAL_SPEED_KMH;
    let bounds = session
        .js("const i = document.querySelector('#trains input[data-key=speed]'); return [Number(i.min), Number(i.max)];")
        .await;
    assert_eq!(
        [bounds[0].as_f64(), bounds[1].as_f64()],
        [Some(b.min), Some(b.max)],
        "the speed input's bounds: {bounds}"
    );
    let m = ptc_brake::api::bounds::SAFETY_MARGIN_M;
    let margin =
        session.js("const i = document.getElementById('safety-margin'); return [Number(i.min), Number(i.max)];").await;
    assert_eq!(
        [margin[0].as_f64(), margin[1].as_f64()],
        [Some(m.min), Some(m.max)],
        "the safety margin's bounds: {margin}"
    );
    // The vehicle library is the schema's.
    let locos = session
        .js("return Array.from(document.querySelectorAll('#trains > li:first-child [data-key=loco] option')).map(o => o.value);")
        .await;
    assert!(locos.as_array().is_some_and(|l| l.len() >= 4 && l.contains(&json!("locomotive_es44ac"))), "{locos}");

    session.screenshot(&shots.join("dashboard-1280x800.png")).await;
    // The whole page at 1280 px wide, for the README.
    let height = session.js("return document.documentElement.scrollHeight;").await.as_i64().expect("height");
    session.post("/window/rect", json!({"width": 1280 + extra(0), "height": height + extra(1)})).await;
    session.wait_for("a viewport as tall as the page", &format!("window.innerHeight >= {height}")).await;
    let shot = if std::env::var("PTC_SAVE_SCREENSHOT").is_ok_and(|v| v == "1") {
        PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("docs/figures/dashboard.png")
    } else {
        shots.join("dashboard.png")
    };
    session.screenshot(&shot).await;
    session.post("/window/rect", json!({"width": 1280 + extra(0), "height": 800 + extra(1)})).await;

    // A 3 + 100-car air-braked train typed into the first card: the same numbers as the API.
    let round = round_of(&session).await;
    enter_long_train(&session, "100").await;
    wait_round_after(&session, "the 3 + 100-car train's round", round).await;
    let page = session.js(READ_PAGE).await;
    let first = &page["trains"][0];
    assert_eq!(
        (first["inputs"]["head"].clone(), first["inputs"]["loaded"].clone()),
        (json!("3"), json!("100")),
        "{first}"
    );
    assert_eq!(number(&first["inputs"]["speed"]), 75.0);
    println!("round after typing the 3 + 100-car train, as the page timed it: {} ms", page["round_ms"]);
    print_timings(&page);
    let predictions = check_against_api(&app, &page).await;
    assert_eq!(predictions[0]["coupler_envelope"].as_array().map(Vec::len), Some(102), "3 + 100 vehicles");
    assert!(predictions[0]["pneumatic"]["max_cylinder_kpa"].as_f64().is_some_and(|k| k > 0.0));

    // A running refresh updates each card as its answer arrives, and can be cancelled; the
    // service's work stops with it.
    select(&session, "#refresh-mode", "thorough").await;
    session.click("#line-form button[type=submit]").await;
    session
        .wait_for(
            "the first card's thorough prediction while the others wait",
            "document.body.dataset.state === 'computing'
             && document.querySelector('#trains > li:nth-child(1) .stop-m').dataset.value !== undefined
             && document.querySelector('#trains > li:last-child .badge').textContent === 'pending'",
        )
        .await;
    app.wait_busy(1).await;
    session.click("#cancel-refresh").await;
    session.wait_for("the cancellation", "document.body.dataset.state === 'cancelled'").await;
    let text = session.js("return document.getElementById('refresh-text').textContent;").await;
    assert!(text.as_str().is_some_and(|t| t.starts_with("cancelled")), "{text}");
    let last = session.js("return document.querySelector('#trains > li:last-child .badge').textContent;").await;
    assert_eq!(last, "cancelled", "the card the cancelled refresh did not reach says so");
    let t0 = Instant::now();
    while app.state.pool.busy() > 0 {
        assert!(t0.elapsed() < Duration::from_secs(5), "the service still simulates 5 s after the cancellation");
        tokio::time::sleep(Duration::from_millis(20)).await;
    }
    println!("pool idle {:.0} ms after the cancellation was shown", t0.elapsed().as_secs_f64() * 1000.0);
    select(&session, "#refresh-mode", "quick").await;
    let round = round_of(&session).await;
    session.click("#line-form button[type=submit]").await;
    wait_round_after(&session, "the quick round again", round).await;

    // A problem from the API is shown next to the field it names.
    let card = "#trains > li:nth-child(2)";
    let round = round_of(&session).await;
    session.type_into(&format!("{card} [data-key=speed]"), "300\u{E007}").await;
    wait_round_after(&session, "the answer to a bad speed", round).await;
    let shown = session
        .js(&format!(
            "const i = document.querySelector('{card} [data-key=speed]');
             const e = document.getElementById(i.getAttribute('aria-describedby'));
             return {{invalid: i.getAttribute('aria-invalid'), text: e.textContent, beside: e.parentElement === i.parentElement,
                      status: document.querySelector('{card}').dataset.status,
                      behind: document.querySelector('{card} + li').dataset.status}};"
        ))
        .await;
    assert_eq!(shown["invalid"], "true", "{shown}");
    assert!(
        shown["text"].as_str().is_some_and(|t| t.contains("250") && t.contains("300")),
        "the bound and the value: {shown}"
    );
    assert_eq!(shown["beside"], true);
    assert_eq!(shown["status"], "error");
    assert_eq!(shown["behind"], "unknown", "the train behind cannot be placed without the length of the train ahead");
    let round = round_of(&session).await;
    session.type_into(&format!("{card} [data-key=speed]"), "70\u{E007}").await;
    wait_round_after(&session, "the speed put back", round).await;

    // Keyboard: labels name every input, and Tab goes from one field to the next.
    let unlabelled = session
        .js("return Array.from(document.querySelectorAll('input, select, textarea')).filter(i => !i.labels || i.labels.length === 0).map(i => i.id);")
        .await;
    assert_eq!(unlabelled, json!([]), "inputs without a label");
    session.type_into(&format!("{card} [data-key=head]"), "2\u{E004}").await;
    let focused = session.js("return document.activeElement.dataset.key || document.activeElement.id;").await;
    assert_eq!(focused, "remote", "Tab moves from the head-end units to the remote units");

    // Add a train at the rear, then remove it again.
    let round = round_of(&session).await;
    let cards = session.js("return document.querySelectorAll('#trains > li').length;").await.as_u64().expect("cards");
    session.click("#add-train").await;
    wait_round_after(&session, "the added train's round", round).await;
    let added = session
        .js(&format!(
            "return document.querySelector('#trains > li:nth-child({}) .stop-m').dataset.value || null;",
            cards + 1
        ))
        .await;
    assert!(number(&added) > 0.0, "the new train has a stopping distance: {added}");
    session.click(&format!("#trains > li:nth-child({}) .remove", cards + 1)).await;
    session.wait_for("the removal", &format!("document.querySelectorAll('#trains > li').length === {cards}")).await;

    // An empty line setting is caught in the page, beside its input.
    session.type_into("#safety-margin", "\u{E007}").await;
    let margin_error = session.js("return document.getElementById('safety-margin-err').textContent;").await;
    assert_eq!(margin_error, "enter a number");
    session.type_into("#safety-margin", "100").await;

    // A narrow screen: one column, nothing wider than the window.
    session.post("/window/rect", json!({"width": 390, "height": 844})).await;
    session.wait_for("the narrow layout", "window.innerWidth < 500").await;
    let narrow = session
        .js("return {overflow: document.documentElement.scrollWidth - window.innerWidth,
                     columns: getComputedStyle(document.querySelector('#trains > li')).gridTemplateColumns.split(' ').length};")
        .await;
    assert_eq!(narrow["columns"], 1, "{narrow}");
    assert!(narrow["overflow"].as_i64().is_some_and(|o| o <= 0), "horizontal overflow: {narrow}");
    session.screenshot(&shots.join("dashboard-narrow.png")).await;

    // Optional: the refresh time of a longer first train (PTC_DASHBOARD_WAGONS=250).
    if let Ok(wagons) = std::env::var("PTC_DASHBOARD_WAGONS") {
        session.post("/window/rect", json!({"width": 1280 + extra(0), "height": 800 + extra(1)})).await;
        let round = round_of(&session).await;
        enter_long_train(&session, &wagons).await;
        wait_round_after(&session, "the longer train's round", round).await;
        let page = session.js(READ_PAGE).await;
        println!("round after typing 3 + {wagons} cars, as the page timed it: {} ms", page["round_ms"]);
        print_timings(&page);
        assert!(page["trains"][0]["stop_value"].is_string(), "{}", page["trains"][0]);
    }

    let errors = session.js("return window.__dashboardErrors;").await;
    assert_eq!(errors, json!([]), "console errors or uncaught exceptions on the page");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn dashboard_in_headless_chromium() {
    let t0 = Instant::now();
    let dir = std::env::temp_dir().join(format!("ptc-dashboard-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    let app = Arc::new(spawn_app().await);
    let (driver, chromium) = Driver::start(&dir).await;
    let session = driver.session(&chromium).await;
    // In its own task so that a failed assertion still closes the browser below.
    let outcome = tokio::spawn(exercise(app.clone(), session.clone(), dir.clone())).await;
    session.close().await;
    drop(driver);
    app.shutdown.shutdown();
    if let Err(e) = outcome {
        if e.is_panic() {
            std::panic::resume_unwind(e.into_panic());
        }
        panic!("the browser test was cancelled: {e}");
    }
    println!("dashboard test: {:.1} s", t0.elapsed().as_secs_f64());
}

/// Without a browser: the page is one self-contained document that may load nothing from
/// elsewhere.
#[tokio::test]
async fn dashboard_is_served_self_contained() {
    let app = spawn_app().await;
    let r = app.client.get(app.url("/dashboard")).send().await.expect("GET /dashboard");
    assert_eq!(r.status(), 200);
    let header = |name: &str| r.headers().get(name).and_then(|v| v.to_str().ok()).unwrap_or_default().to_string();
    assert!(header("content-type").starts_with("text/html"), "{}", header("content-type"));
    let csp = header("content-security-policy");
    assert!(csp.contains("default-src 'none'") && csp.contains("connect-src 'self'"), "{csp}");
    let html = r.text().await.expect("body");
    let foreign: Vec<&str> = html
        .match_indices("://")
        .map(|(i, _)| &html[html[..i].rfind(['"', '\'', ' ', '(']).map_or(0, |j| j + 1)..(i + 30).min(html.len())])
        .filter(|s| !s.starts_with("http://www.w3.org/2000/svg"))
        // The vendored uPlot's banner comment names its home; it is no reference.
        .filter(|s| !s.starts_with("https://github.com/leeoniya/uPlot"))
        .collect();
    assert!(foreign.is_empty(), "external references: {foreign:?}");
    assert!(!html.contains("<script src") && !html.contains("<link"), "everything is inline");
    assert!(
        html.contains("/predict") && html.contains("/spacing") && html.contains("/enforcement"),
        "the page calls the API"
    );
    assert!(html.contains("var uPlot="), "uPlot is inlined");
}
