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

/// What the page shows, card by card: its inputs and its numbers.
const READ_PAGE: &str = r#"
return {
  round: Number(document.body.dataset.round),
  errors: window.__dashboardErrors,
  trains: Array.from(document.querySelectorAll('#trains > li')).map(li => {
    const input = k => li.querySelector('[data-key="' + k + '"]').value;
    const dd = c => li.querySelector('.' + c);
    return {
      name: input('name'), locomotives: Number(input('locomotives')), wagons: Number(input('wagons')),
      load: input('load'), speed: Number(input('speed')), mu: Number(input('mu')), motor: input('motor'),
      control: input('control'), gap: Number(input('gap')),
      stop_value: dd('stop-m').dataset.value || null, stop_text: dd('stop-m').textContent,
      spacing_status: dd('spacing').dataset.status || null, margin_value: dd('spacing').dataset.value || null,
      card_status: li.dataset.status, badge: li.querySelector('.badge').textContent,
      speed_points: (li.querySelector('.speed-plot polyline.curve:not(.marker)') || {getAttribute: () => ''}).getAttribute('points').split(' ').length,
      coupler_bars: li.querySelectorAll('.coupler-plot rect.buff.bar').length,
    };
  }),
  margin: Number(document.getElementById('safety-margin').value),
  target: Number(document.getElementById('line-target').value),
  note: document.getElementById('capabilities').textContent,
  foreign: performance.getEntriesByType('resource').map(e => e.name).filter(n => !n.startsWith(location.origin)),
  viewport: [window.innerWidth, window.innerHeight],
};
"#;

/// The request the page should have sent for a card, rebuilt from the card's inputs.
fn request_of(t: &Value) -> Value {
    let mut consist = vec![json!({"preset": "locomotive_sd90mac", "count": t["locomotives"]})];
    if t["wagons"].as_f64().unwrap_or(0.0) > 0.0 {
        consist.push(json!({"preset": t["load"], "count": t["wagons"]}));
    }
    let control = match t["control"].as_str().unwrap_or_default() {
        "mrac" => json!({"mrac": {}}),
        "pid" => json!({"pid": {}}),
        notch => json!({"notch": notch.trim_start_matches("notch").parse::<u8>().expect("notchN")}),
    };
    // The page's UNCERTAINTY_WANTED, every key of which this service's schema declares.
    let uncertainty = json!({"adhesion_relative_sd": 0.15, "mass_relative_sd": 0.03, "brake_force_relative_sd": 0.1,
                             "samples": 100, "seed": 7, "confidence": [0.5, 0.95]});
    json!({"consist": consist, "initial_speed_kmh": t["speed"], "adhesion": {"constant": t["mu"]},
           "braking": {"motor": t["motor"], "control": control}, "output": {"trace": true},
           "uncertainty": uncertainty})
}

fn number(v: &Value) -> f64 {
    v.as_str().and_then(|s| s.parse().ok()).unwrap_or_else(|| panic!("not a number in the DOM: {v}"))
}

/// Each card's numbers against direct API calls with the request rebuilt from its inputs.
async fn check_against_api(app: &TestApp, page: &Value) {
    let trains = page["trains"].as_array().expect("trains");
    for (i, t) in trains.iter().enumerate() {
        let p = app.predict(&request_of(t)).await;
        let stop = p["stopping_distance_m"].as_f64().expect("the demo trains stop");
        assert_eq!(number(&t["stop_value"]), stop, "train {i} ({}): DOM against /predict", t["name"]);
        assert_eq!(t["stop_text"], format!("{stop:.1} m"), "train {i}: the number shown");
        let mut body = json!({"follower": request_of(t), "gap_m": t["gap"], "safety_margin_m": page["margin"]});
        if i == 0 {
            body["gap_m"] = page["target"].clone();
        } else {
            body["leader"] = request_of(&trains[i - 1]);
        }
        let s = app.post("/spacing", &body).await;
        assert_eq!(s.status, 200, "{}", s.body);
        assert_eq!(t["spacing_status"], s.body["status"], "train {i}: spacing status");
        assert_eq!(t["card_status"], s.body["status"], "train {i}: card status");
        assert_eq!(number(&t["margin_value"]), s.body["margin_m"].as_f64().expect("margin"), "train {i}: margin");
        let couplers = p["coupler_envelope"].as_array().map_or(0, Vec::len);
        assert_eq!(t["coupler_bars"], couplers, "train {i}: one buff bar per coupler");
        let samples = p["trace"]["distance_m"].as_array().map_or(0, Vec::len);
        assert_eq!(t["speed_points"], samples, "train {i}: the speed curve has every trace sample");
    }
}

async fn exercise(app: Arc<TestApp>, session: Session, shots: PathBuf) {
    session.post("/url", json!({"url": app.url("/dashboard")})).await;
    // The window's size includes the browser's own frame: size it for a 1280×800 viewport.
    let frame =
        session.js("return [window.outerWidth - window.innerWidth, window.outerHeight - window.innerHeight];").await;
    let extra = |i: usize| frame[i].as_i64().unwrap_or(0);
    session.post("/window/rect", json!({"width": 1280 + extra(0), "height": 800 + extra(1)})).await;
    session.wait_for("a 1280×800 viewport", "window.innerWidth === 1280 && window.innerHeight === 800").await;
    session.wait_for("the first predictions", "Number(document.body.dataset.round) >= 1").await;
    let page = session.js(READ_PAGE).await;
    assert_eq!(page["viewport"], json!([1280, 800]), "the window is 1280×800");
    let trains = page["trains"].as_array().expect("trains");
    assert!(trains.len() >= 3, "the demo line has several trains: {page}");
    let statuses: Vec<&str> = trains.iter().filter_map(|t| t["badge"].as_str()).collect();
    assert!(statuses.iter().all(|s| ["clear", "caution", "violation"].contains(s)), "{statuses:?}");
    assert_eq!(page["foreign"], json!([]), "nothing loaded from elsewhere");
    // This service offers uncertainty and /enforcement: the muted note names neither as missing.
    let note = page["note"].as_str().unwrap_or_default();
    assert!(
        !note.contains("/enforcement") && !note.contains("uncertainty"),
        "the note names only what is missing: {note}"
    );
    check_against_api(&app, &page).await;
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
    let first_round_ms = session.js("return document.getElementById('service-status').dataset.lastRoundMs;").await;
    println!("first round of predictions and spacings, as the page timed it: {} ms", number(&first_round_ms));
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

    // Edit the second train's speed with the keyboard (Enter submits) and see the answer change.
    let card = "#trains > li:nth-child(2)";
    let before = page["trains"][1]["stop_value"].clone();
    let round = page["round"].as_u64().expect("round");
    session.type_into(&format!("{card} [data-key=speed]"), "45\u{E007}").await;
    session
        .wait_for(
            "the edited train's new prediction",
            &format!("Number(document.body.dataset.round) > {round} && document.querySelector('{card} .stop-m').dataset.value !== {before}"),
        )
        .await;
    let page = session.js(READ_PAGE).await;
    assert_eq!(page["trains"][1]["speed"], 45.0);
    check_against_api(&app, &page).await;
    assert!(number(&page["trains"][1]["stop_value"]) < number(&before), "slower, so a shorter stop");

    // A problem from the API is shown next to the field it names.
    let round = page["round"].as_u64().expect("round");
    session.type_into(&format!("{card} [data-key=speed]"), "300\u{E007}").await;
    session.wait_for("the answer to a bad speed", &format!("Number(document.body.dataset.round) > {round}")).await;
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
    assert_eq!(shown["behind"], "unknown", "the train behind has nothing to be spaced against");

    // Keyboard: labels name every input, and Tab goes from one field to the next.
    let unlabelled = session
        .js("return Array.from(document.querySelectorAll('input, select')).filter(i => !i.labels || i.labels.length === 0).map(i => i.id);")
        .await;
    assert_eq!(unlabelled, json!([]), "inputs without a label");
    session.type_into(&format!("{card} [data-key=locomotives]"), "1\u{E004}").await;
    let focused = session.js("return document.activeElement.dataset.key || document.activeElement.id;").await;
    assert_eq!(focused, "wagons", "Tab moves from locomotives to wagons");

    // Add a train at the rear, then remove it again.
    let round = session.js("return Number(document.body.dataset.round);").await.as_u64().expect("round");
    let cards = trains.len();
    session.click("#add-train").await;
    session
        .wait_for("the added train's prediction", &format!("Number(document.body.dataset.round) > {round} && document.querySelectorAll('#trains > li').length === {}", cards + 1))
        .await;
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

    let errors = session.js("return window.__dashboardErrors;").await;
    assert_eq!(errors, json!([]), "console errors or uncaught exceptions on the page");

    future_fields(&session, &app, &shots, &frame).await;
}

/// Stands in for the parts of the service that do not exist yet, in the browser only: answers
/// with the shapes of `ptc.md` (`uncertainty` in the schema, `distribution`, `POST
/// /enforcement`) and `airbrake.md` (a per-vehicle cylinder-pressure trace), built around the
/// real service's answers, so that the page's drawing of them runs and is checked now. The
/// numbers are placeholders for rendering, not predictions.
const FUTURE_SERVICE: &str = r#"
(() => {
  const real = window.fetch.bind(window);
  const json = (v) => new Response(JSON.stringify(v), { status: 200, headers: { "content-type": "application/json" } });
  window.__sentUncertainty = [];
  const strip = (r) => { if (r && r.uncertainty) { window.__sentUncertainty.push(Object.keys(r.uncertainty)); delete r.uncertainty; } return r; };
  const forward = async (path, init, body) => (await real(path, Object.assign({}, init, { body: JSON.stringify(body) }))).json();
  window.fetch = async (path, init) => {
    init = init || {};
    if (path === "/openapi.json") {
      const doc = await (await real(path, init)).json();
      doc.components.schemas.PredictRequest.properties.uncertainty = { type: "object", properties: {
        adhesion_relative_sd: { type: "number" }, samples: { type: "integer" }, seed: { type: "integer" }, confidence: { type: "array" } } };
      doc.paths["/enforcement"] = { post: {} };
      return json(doc);
    }
    if (path === "/predict") {
      // A real refusal (503 while an earlier round drains) goes to the page as it came.
      const r = await real(path, Object.assign({}, init, { body: JSON.stringify(strip(JSON.parse(init.body))) }));
      if (!r.ok) return r;
      const p = await r.json();
      const d = p.stopping_distance_m;
      p.distribution = { samples: 100, seed: 7, nominal_m: d, mean_m: d, sd_m: 0.05 * d, not_stopped_share: 0,
        quantiles: [{ p: 0.5, stopping_distance_m: d, ci95_m: [0.99 * d, 1.01 * d] }, { p: 0.95, stopping_distance_m: 1.1 * d, ci95_m: [1.08 * d, 1.12 * d] }],
        histogram: { edges_m: [0.9 * d, 0.95 * d, d, 1.05 * d, 1.1 * d, 1.15 * d], counts: [5, 20, 40, 25, 10] } };
      const vehicles = p.coupler_envelope.length + 1;
      p.trace.brake_cylinder_kpa = p.trace.time_s.map((t) => Array.from({ length: vehicles }, (_, i) => Math.max(0, 441 * (1 - Math.exp(-(t - 0.5 * i) / 7)))));
      return json(p);
    }
    if (path === "/spacing") {
      const b = JSON.parse(init.body);
      strip(b.follower); strip(b.leader);
      return json(await forward(path, init, b));
    }
    if (path === "/enforcement") {
      const b = JSON.parse(init.body);
      const p = await forward("/predict", init, strip(b.train));
      const v_mps = b.train.initial_speed_kmh / 3.6;
      const braking = p.stopping_distance_m;
      const enforcement = b.target.distance_m - braking - 2 * v_mps;
      const warning = enforcement - 10 * v_mps;
      return json({ status: enforcement <= 0 ? "enforce" : warning <= 0 ? "warning" : "clear", braking_distance_m: braking,
        enforcement_distance_m: enforcement, warning_distance_m: warning,
        curve: [{ speed_kmh: 0, braking_distance_m: 0, braking_start_m: b.target.distance_m },
                { speed_kmh: b.train.initial_speed_kmh, braking_distance_m: braking, braking_start_m: b.target.distance_m - braking }] });
    }
    return real(path, init);
  };
})();
"#;

/// The page with the fields the service will gain: each is drawn, with no page error.
async fn future_fields(session: &Session, app: &TestApp, shots: &Path, frame: &Value) {
    let extra = |i: usize| frame[i].as_i64().unwrap_or(0);
    session.post("/window/rect", json!({"width": 1280 + extra(0), "height": 800 + extra(1)})).await;
    session
        .post(
            "/goog/cdp/execute",
            json!({"cmd": "Page.addScriptToEvaluateOnNewDocument", "params": {"source": FUTURE_SERVICE}}),
        )
        .await;
    session.post("/url", json!({"url": app.url("/dashboard")})).await;
    session.wait_for("the first predictions with the future fields", "Number(document.body.dataset.round) >= 1").await;
    let seen = session
        .js(r#"
          const li = document.querySelector('#trains > li:nth-child(2)');
          return {
            nominal: li.querySelector('.stop-m').dataset.value, p95: li.querySelector('.p95-m').dataset.value,
            histogram_hidden: li.querySelector('.histogram-figure').hidden,
            bars: li.querySelectorAll('.histogram-plot rect').length,
            cylinder_hidden: li.querySelector('.cylinder-figure').hidden,
            cells: li.querySelectorAll('.cylinder-plot rect').length,
            samples: li.querySelector('.speed-plot polyline.curve:not(.marker)').getAttribute('points').split(' ').length,
            couplers: li.querySelectorAll('.coupler-plot rect.buff.bar').length,
            enforcement: li.querySelector('.enforcement').textContent,
            labels: Array.from(li.querySelectorAll('.speed-plot text')).map(t => t.textContent).join(' | '),
            note: document.getElementById('capabilities').textContent,
            sent: window.__sentUncertainty, errors: window.__dashboardErrors,
          };"#)
        .await;
    let nominal = number(&seen["nominal"]);
    assert_eq!(number(&seen["p95"]), 1.1 * nominal, "P95 from the distribution: {seen}");
    assert_eq!((seen["histogram_hidden"].clone(), seen["bars"].clone()), (json!(false), json!(5)), "{seen}");
    let vehicles = seen["couplers"].as_u64().expect("couplers") + 1;
    assert_eq!(seen["cylinder_hidden"], false, "{seen}");
    assert_eq!(
        seen["cells"].as_u64(),
        seen["samples"].as_u64().map(|n| n * vehicles),
        "one cell per sample and vehicle: {seen}"
    );
    assert!(seen["enforcement"].as_str().is_some_and(|t| t.contains("brake within")), "{seen}");
    let labels = seen["labels"].as_str().unwrap_or_default();
    assert!(labels.contains("warning") && labels.contains("enforcement"), "markers on the speed plot: {labels}");
    assert!(seen["note"].as_str().is_some_and(|n| !n.contains("/enforcement") && !n.contains("uncertainty")), "{seen}");
    let known = json!(["adhesion_relative_sd", "samples", "seed", "confidence"]);
    let sent = seen["sent"].as_array().expect("sent");
    assert!(!sent.is_empty() && sent.iter().all(|k| *k == known), "only the keys the schema declares: {seen}");
    assert_eq!(seen["errors"], json!([]), "page errors with the future fields");
    session.screenshot(&shots.join("dashboard-future-fields.png")).await;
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
        .collect();
    assert!(foreign.is_empty(), "external references: {foreign:?}");
    assert!(!html.contains("<script src") && !html.contains("<link"), "everything is inline");
    assert!(html.contains("/predict") && html.contains("/spacing"), "the page calls the API");
}
