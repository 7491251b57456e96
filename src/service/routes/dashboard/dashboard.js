"use strict";
// The dispatch dashboard: a line of trains, each predicted with POST /predict and checked
// against the train ahead with POST /spacing. Everything is drawn by hand in SVG (no library).
// Fields that later versions of the service will add (distribution, /enforcement, the air
// brake's cylinder pressures) are detected in /openapi.json and in the answers, and drawn when
// present, so the page needs no change when they land.

(function () {
  const SVG_NS = "http://www.w3.org/2000/svg";

  // The demo line, front first. Gaps are from each train's front to the rear of the train ahead.
  const DEMO_LINE = [
    { name: "M 210 mixed", locomotives: 2, wagons: 6, load: "wagon_loaded", speed: 60, mu: 0.3, motor: "ac", control: "mrac", gap: 0 },
    { name: "U 415 grain", locomotives: 1, wagons: 8, load: "wagon_loaded", speed: 70, mu: 0.25, motor: "dc", control: "notch3", gap: 1400 },
    { name: "L 77 local", locomotives: 1, wagons: 4, load: "wagon_loaded", speed: 90, mu: 0.12, motor: "dc", control: "notch2", gap: 600 },
    { name: "E 102 empties", locomotives: 1, wagons: 10, load: "wagon_empty", speed: 100, mu: 0.1, motor: "ac", control: "pid", gap: 500 },
  ];

  // Sent only when the service's PredictRequest schema declares `uncertainty`, and then only
  // the keys that schema knows.
  const UNCERTAINTY_WANTED = {
    adhesion_relative_sd: 0.15, mass_relative_sd: 0.03, brake_force_relative_sd: 0.1,
    samples: 100, seed: 7, confidence: [0.5, 0.95],
  };

  const state = {
    trains: [],
    nextId: 1,
    generation: 0,
    rounds: 0,
    caps: { uncertaintyKeys: null, enforcement: false },
    results: [],
  };

  const $ = (sel, root) => (root || document).querySelector(sel);
  const $$ = (sel, root) => Array.from((root || document).querySelectorAll(sel));

  function fmt(x, digits) {
    if (x === null || x === undefined || !Number.isFinite(x)) return "–";
    return x.toFixed(digits);
  }

  function svg(tag, attrs, parent) {
    const node = document.createElementNS(SVG_NS, tag);
    for (const [k, v] of Object.entries(attrs || {})) node.setAttribute(k, String(v));
    if (parent) parent.appendChild(node);
    return node;
  }

  function svgText(parent, x, y, content, attrs) {
    const t = svg("text", Object.assign({ x, y }, attrs || {}), parent);
    t.textContent = content;
    return t;
  }

  function clear(node) {
    while (node.firstChild) node.removeChild(node.firstChild);
  }

  // Round axis ticks: about `count` of them across [lo, hi].
  function ticks(lo, hi, count) {
    const span = hi - lo;
    if (!(span > 0)) return [lo];
    const raw = span / count;
    const mag = Math.pow(10, Math.floor(Math.log10(raw)));
    const step = [1, 2, 2.5, 5, 10].map((m) => m * mag).find((s) => s >= raw) || raw;
    const out = [];
    for (let v = Math.ceil(lo / step) * step; v <= hi + step * 1e-9; v += step) out.push(Math.abs(v) < step * 1e-9 ? 0 : v);
    return out;
  }

  // ---- the service ----------------------------------------------------------------------

  function token() {
    return $("#auth-token").value.trim();
  }

  // How often a call is repeated after a 503 (pool full) before the page shows the problem.
  const RETRIES_ON_503 = 8;

  // Runs f over items one after another (f may return a promise or null), in order.
  async function inTurn(items, f) {
    const out = [];
    for (let i = 0; i < items.length; i++) out.push(await f(items[i], i));
    return out;
  }

  async function call(method, path, body) {
    const headers = { accept: "application/json, application/problem+json" };
    if (body !== undefined) headers["content-type"] = "application/json";
    if (token()) headers.authorization = "Bearer " + token();
    let res;
    // A full pool answers 503 with Retry-After: wait as told and ask again, a few times, as
    // another client's (or this page's previous round's) sampled requests drain.
    for (let attempt = 0; ; attempt++) {
      try {
        res = await fetch(path, { method, headers, body: body === undefined ? undefined : JSON.stringify(body) });
      } catch (e) {
        return { ok: false, problem: { title: "Service unreachable", detail: String(e) } };
      }
      if (res.status !== 503 || attempt >= RETRIES_ON_503) break;
      const wait_s = Number(res.headers.get("retry-after")) || 1;
      await new Promise((resolve) => setTimeout(resolve, 1000 * Math.min(wait_s, 5)));
    }
    let data = null;
    try {
      data = await res.json();
    } catch (e) {
      data = null;
    }
    if (res.ok) return { ok: true, data };
    const problem = data && typeof data === "object" ? data : { title: "HTTP " + res.status, detail: res.statusText };
    return { ok: false, status: res.status, problem };
  }

  function resolveRef(doc, schema) {
    let s = schema;
    for (let i = 0; s && s.$ref && i < 10; i++) {
      const name = s.$ref.split("/").pop();
      s = doc.components && doc.components.schemas ? doc.components.schemas[name] : null;
    }
    return s;
  }

  // A schema with its Option<T> wrapper (oneOf [null, T]) and $refs taken off.
  function unwrap(doc, schema) {
    let s = resolveRef(doc, schema);
    for (const alt of (s && (s.oneOf || s.anyOf)) || []) {
      const r = resolveRef(doc, alt);
      if (r && r.type !== "null") s = r;
    }
    return s;
  }

  // The schema at "Root.a.b" of the OpenAPI document's components.
  function schemaAt(doc, dotted) {
    const [root, ...path] = dotted.split(".");
    let s = unwrap(doc, { $ref: "#/components/schemas/" + root });
    for (const key of path) s = unwrap(doc, s && s.properties ? s.properties[key] : null);
    return s;
  }

  // The service's bounds on the inputs that carry them (data-bounds): its OpenAPI document
  // states each once (from api::bounds), so the page restates none.
  function applyBounds(doc) {
    const inputs = [...$$("input[data-bounds]"), ...$("#train-template").content.querySelectorAll("input[data-bounds]")];
    for (const input of inputs) {
      const s = schemaAt(doc, input.dataset.bounds);
      if (s && typeof s.minimum === "number") input.min = String(s.minimum);
      if (s && typeof s.maximum === "number") input.max = String(s.maximum);
    }
  }

  // Which optional parts the service offers, and its bounds, from its own OpenAPI document.
  async function detectCapabilities() {
    const answer = await call("GET", "/openapi.json");
    if (!answer.ok || !answer.data) return;
    const doc = answer.data;
    applyBounds(doc);
    const request = resolveRef(doc, { $ref: "#/components/schemas/PredictRequest" });
    const property = request && request.properties ? request.properties.uncertainty : null;
    if (property) {
      let u = resolveRef(doc, property);
      // Option<T> is written as oneOf [null, T].
      const alternatives = (u && (u.oneOf || u.anyOf)) || [];
      for (const alt of alternatives) {
        const r = resolveRef(doc, alt);
        if (r && r.properties) u = r;
      }
      state.caps.uncertaintyKeys = u && u.properties ? Object.keys(u.properties) : [];
    }
    state.caps.enforcement = Boolean(doc.paths && doc.paths["/enforcement"] && doc.paths["/enforcement"].post);
  }

  async function serviceStatus() {
    const health = await call("GET", "/healthz");
    $("#service-status").textContent = health.ok
      ? "service ok · model " + health.data.model_version
      : "service not answering: " + (health.problem.detail || health.problem.title);
  }

  // ---- requests -------------------------------------------------------------------------

  function controlSpec(control) {
    if (control === "mrac") return { mrac: {} };
    if (control === "pid") return { pid: {} };
    return { notch: Number(control.replace("notch", "")) };
  }

  function predictRequest(t) {
    const consist = [{ preset: "locomotive_sd90mac", count: t.locomotives }];
    if (t.wagons > 0) consist.push({ preset: t.load, count: t.wagons });
    const req = {
      consist,
      initial_speed_kmh: t.speed,
      adhesion: { constant: t.mu },
      braking: { motor: t.motor, control: controlSpec(t.control) },
      output: { trace: true },
    };
    const keys = state.caps.uncertaintyKeys;
    if (keys && keys.length) {
      const u = {};
      for (const k of keys) if (k in UNCERTAINTY_WANTED) u[k] = UNCERTAINTY_WANTED[k];
      req.uncertainty = u;
    }
    return req;
  }

  function consistSummary(t) {
    const locos = t.locomotives + " × SD90MAC " + t.motor.toUpperCase();
    const wagons = t.wagons > 0 ? " + " + t.wagons + " " + (t.load === "wagon_empty" ? "empty" : "loaded") + " wagon" + (t.wagons === 1 ? "" : "s") : "";
    const control = { mrac: "MRAC", pid: "PID", notch1: "notch 1", notch2: "notch 2", notch3: "notch 3" }[t.control] || t.control;
    return locos + wagons + " · " + fmt(t.speed, 0) + " km/h · μ " + t.mu + " · " + control;
  }

  // ---- the train list -------------------------------------------------------------------

  function cardOf(index) {
    return $$("#trains > li")[index];
  }

  function buildTrainList() {
    const list = $("#trains");
    clear(list);
    const template = $("#train-template");
    state.trains.forEach((t, i) => {
      const li = template.content.firstElementChild.cloneNode(true);
      li.dataset.trainIndex = String(i);
      li.dataset.trainId = t.id;
      li.dataset.first = String(i === 0);
      $(".train-title", li).textContent = (i + 1) + ". " + t.name;
      for (const input of $$("[data-key]", li)) {
        const key = input.dataset.key;
        input.id = t.id + "-" + key;
        input.name = key;
        const label = $('label[data-for="' + key + '"]', li);
        if (label) label.htmlFor = input.id;
        const error = input.parentElement.querySelector(".field-error");
        if (error) {
          error.id = input.id + "-err";
          input.setAttribute("aria-describedby", error.id);
        }
        input.value = String(t[key]);
      }
      const gap = $('[data-key="gap"]', li);
      gap.disabled = i === 0;
      if (i === 0) gap.tabIndex = -1;
      $(".train-error", li).id = t.id + "-error";
      $(".speed-plot", li).setAttribute("aria-label", "Speed against distance, " + t.name);
      $(".coupler-plot", li).setAttribute("aria-label", "Coupler-force envelope, " + t.name);
      $(".consist-summary", li).textContent = consistSummary(t);
      $("form", li).addEventListener("submit", (e) => {
        e.preventDefault();
        if (readTrain(li, t)) recompute();
      });
      $(".remove", li).addEventListener("click", () => {
        state.trains = state.trains.filter((x) => x !== t);
        buildTrainList();
        const next = cardOf(Math.min(i, state.trains.length - 1));
        (next ? $("input", next) : $("#add-train")).focus();
        recompute();
      });
      $(".remove", li).disabled = state.trains.length === 1;
      list.appendChild(li);
    });
  }

  function setFieldError(input, message) {
    const error = input.id ? document.getElementById(input.id + "-err") : null;
    if (message) input.setAttribute("aria-invalid", "true");
    else input.removeAttribute("aria-invalid");
    if (error) error.textContent = message || "";
  }

  function clearErrors() {
    for (const input of $$("input, select")) setFieldError(input, "");
    for (const p of $$(".train-error")) p.textContent = "";
  }

  // Reads a card's inputs into its train; false (with the reasons shown) when one is not a number.
  function readTrain(li, t) {
    let ok = true;
    const next = {};
    for (const input of $$("[data-key]", li)) {
      const key = input.dataset.key;
      setFieldError(input, "");
      if (input.type === "number") {
        if (input.disabled) {
          next[key] = t[key];
          continue;
        }
        const v = input.value.trim() === "" ? NaN : Number(input.value);
        if (!Number.isFinite(v)) {
          setFieldError(input, "enter a number");
          ok = false;
          continue;
        }
        next[key] = v;
      } else {
        next[key] = input.value;
      }
    }
    if (!ok) return false;
    Object.assign(t, next);
    $(".train-title", li).textContent = (Number(li.dataset.trainIndex) + 1) + ". " + t.name;
    $(".consist-summary", li).textContent = consistSummary(t);
    return true;
  }

  function readLine() {
    let ok = true;
    const out = {};
    for (const [id, key] of [["safety-margin", "margin"], ["line-target", "target"]]) {
      const input = document.getElementById(id);
      setFieldError(input, "");
      const v = input.value.trim() === "" ? NaN : Number(input.value);
      if (!Number.isFinite(v)) {
        setFieldError(input, "enter a number");
        ok = false;
      }
      out[key] = v;
    }
    return ok ? out : null;
  }

  // Puts a problem next to the input its `field` names; `index` is the train whose request it
  // answers, `leaderIndex` the train ahead in a spacing request.
  function showProblem(problem, index, leaderIndex) {
    let field = problem.field || "";
    let target = index;
    if (field.startsWith("follower.")) field = field.slice("follower.".length);
    else if (field.startsWith("leader.") || field.startsWith("train.")) {
      if (field.startsWith("leader.")) target = leaderIndex;
      field = field.slice(field.indexOf(".") + 1);
    }
    let detail = problem.detail || problem.title || "the service refused the request";
    if (problem.field && detail.startsWith(problem.field + ": ")) detail = detail.slice(problem.field.length + 2);
    let input = null;
    if (field === "safety_margin_m") input = $("#safety-margin");
    else if (field === "gap_m" && index === 0) input = $("#line-target");
    else if (field && target !== null && target !== undefined) {
      const li = cardOf(target);
      if (li) {
        input = $('[data-field="' + field + '"]', li);
        if (!input) {
          // The nearest input for a deeper or a list-wide path (e.g. `braking.control.notch`, `consist`).
          const candidates = $$("[data-field]", li).filter((el) => field.startsWith(el.dataset.field) || el.dataset.field.startsWith(field));
          input = candidates[0] || null;
        }
      }
    }
    if (input) {
      setFieldError(input, detail);
      return;
    }
    const li = cardOf(target === null || target === undefined ? index : target);
    if (li) {
      const p = $(".train-error", li);
      p.textContent = (p.textContent ? p.textContent + " · " : "") + (problem.title ? problem.title + ": " : "") + detail;
    }
  }

  // ---- computing ------------------------------------------------------------------------

  async function recompute() {
    const generation = ++state.generation;
    clearErrors();
    const line = readLine();
    if (!line) {
      document.body.dataset.state = "invalid";
      return;
    }
    document.body.dataset.state = "computing";
    const started = performance.now();
    const trains = state.trains.slice();
    const requests = trains.map(predictRequest);
    // One call at a time: an uncertain request counts against the service's admission as the
    // samples it runs, so concurrent ones would be turned away (503) rather than queued.
    const predictions = await inTurn(requests, (r) => call("POST", "/predict", r));
    const spacings = await inTurn(trains, (t, i) => {
      if (!predictions[i].ok || (i > 0 && !predictions[i - 1].ok)) return null;
      const body = { follower: requests[i], gap_m: i === 0 ? line.target : t.gap, safety_margin_m: line.margin };
      if (i > 0) body.leader = requests[i - 1];
      return call("POST", "/spacing", body);
    });
    const enforcements = await inTurn(trains, (t, i) => {
      if (!state.caps.enforcement || !predictions[i].ok) return null;
      // The nominal train: at a confidence every point of the braking curve is a distribution
      // of its own, which costs the curve's length in samples; the P95 above is the confident one.
      const train = Object.assign({}, requests[i]);
      delete train.uncertainty;
      return call("POST", "/enforcement", { train, target: { distance_m: i === 0 ? line.target : t.gap, speed_kmh: 0 } });
    });
    if (generation !== state.generation) return; // a newer edit started its own round
    clearErrors();
    state.results = trains.map((t, i) => ({ train: t, prediction: predictions[i], spacing: spacings[i], enforcement: enforcements[i] }));
    state.results.forEach((r, i) => renderTrain(i, r, line));
    renderLine(line);
    state.rounds += 1;
    $("#service-status").dataset.lastRoundMs = String(Math.round(performance.now() - started));
    document.body.dataset.round = String(state.rounds);
    document.body.dataset.state = "ready";
  }

  function statusOf(r) {
    if (!r.prediction.ok) return "error";
    if (r.spacing && r.spacing.ok) return r.spacing.data.status;
    // No spacing request was made: the train ahead has no prediction to compare with.
    return r.spacing ? "error" : "unknown";
  }

  function setValue(dd, text, value, muted) {
    clear(dd);
    if (muted) {
      const span = document.createElement("span");
      span.className = "muted";
      span.textContent = text;
      dd.appendChild(span);
    } else {
      dd.textContent = text;
    }
    if (value === undefined || value === null) delete dd.dataset.value;
    else dd.dataset.value = String(value);
  }

  function renderTrain(index, r, line) {
    const li = cardOf(index);
    if (!li) return;
    const status = statusOf(r);
    li.dataset.status = status;
    $(".badge", li).textContent = status;
    const notes = [];
    if (!r.prediction.ok) {
      showProblem(r.prediction.problem, index, index - 1);
      for (const sel of [".stop-m", ".stop-s", ".p95-m", ".spacing", ".enforcement", ".coupler-max", ".lockup"]) setValue($(sel, li), "–");
      for (const sel of [".speed-plot", ".coupler-plot"]) clear($(sel, li));
      return;
    }
    const p = r.prediction.data;
    if (p.stopped) setValue($(".stop-m", li), fmt(p.stopping_distance_m, 1) + " m", p.stopping_distance_m);
    else setValue($(".stop-m", li), "does not stop (" + (p.not_stopped_reason || "cap reached") + "; " + fmt(p.distance_travelled_m, 0) + " m run)", null);
    setValue($(".stop-s", li), p.stopped ? fmt(p.stopping_time_s, 1) + " s" : "–", p.stopping_time_s);

    const q95 = p.distribution && Array.isArray(p.distribution.quantiles)
      ? p.distribution.quantiles.find((q) => Math.abs(q.p - 0.95) < 1e-9) : null;
    if (q95) setValue($(".p95-m", li), q95.stopping_distance_m === null ? "beyond the samples that stop" : fmt(q95.stopping_distance_m, 1) + " m", q95.stopping_distance_m);
    else if (p.distribution) setValue($(".p95-m", li), "no 0.95 quantile in the answer", null, true);
    else if (state.caps.uncertaintyKeys) setValue($(".p95-m", li), "no distribution in this answer", null, true);
    else setValue($(".p95-m", li), "not offered yet (uncertainty)", null, true);

    const spacingDd = $(".spacing", li);
    if (r.spacing && r.spacing.ok) {
      const s = r.spacing.data;
      const against = index === 0 ? "stop target" : "train ahead";
      if (s.margin_m === null) setValue(spacingDd, s.status + ": " + s.detail, null);
      else {
        setValue(spacingDd, s.status + " · margin " + fmt(s.margin_m, 0) + " m", s.margin_m);
        const sub = document.createElement("span");
        sub.className = "muted sub";
        sub.textContent = "needs " + fmt(s.required_spacing_m, 0) + " m to the " + against;
        spacingDd.appendChild(sub);
      }
      if (s.wheel_lockup) {
        const slid = document.createElement("small");
        slid.textContent = "a wheel of this train slid: its distance is optimistic";
        spacingDd.appendChild(slid);
      }
      spacingDd.dataset.status = s.status;
      spacingDd.title = s.detail;
    } else if (r.spacing) {
      setValue(spacingDd, "not assessed", null);
      delete spacingDd.dataset.status;
      showProblem(r.spacing.problem, index, index - 1);
    } else {
      setValue(spacingDd, "not assessed: the train ahead has no prediction", null, true);
      delete spacingDd.dataset.status;
    }

    const enforcementDd = $(".enforcement", li);
    if (r.enforcement && r.enforcement.ok) {
      const e = r.enforcement.data;
      // The service never answers `clear` on a run that slid or did not stop; say why here.
      const caveat = e.wheel_lockup ? " · a wheel slid: the distance is optimistic" : e.stopped === false ? " · a run did not stop" : "";
      setValue(enforcementDd, (e.status || "") + " (" + (e.basis || "nominal") + ") · brake within " + fmt(e.enforcement_distance_m, 0) + " m, warn within " + fmt(e.warning_distance_m, 0) + " m" + caveat, e.enforcement_distance_m);
      enforcementDd.dataset.status = e.status;
      enforcementDd.title = e.detail || "";
    } else if (r.enforcement) {
      setValue(enforcementDd, "not assessed", null);
      showProblem(r.enforcement.problem, index, index - 1);
    } else {
      setValue(enforcementDd, "not offered yet (/enforcement)", null, true);
    }

    setValue($(".coupler-max", li), fmt(p.max_coupler_force_kn, 0) + " kN of " + fmt(p.coupler_limit_kn, 0) + (p.coupler_limit_exceeded ? " kN: limit exceeded" : " kN"), p.max_coupler_force_kn);
    setValue($(".lockup", li), p.wheel_lockup ? "wheel lock-up" : "no lock-up" + (p.adhesion_limit_time_s > 0 ? " (" + fmt(p.adhesion_limit_time_s, 2) + " s at the adhesion limit)" : ""), null);

    const markers = [];
    if (index === 0) markers.push({ x: line.target, label: "stop target", cls: status });
    else markers.push({ x: r.train.gap, label: "rear of train ahead", cls: status });
    if (r.enforcement && r.enforcement.ok) {
      const e = r.enforcement.data;
      if (Number.isFinite(e.warning_distance_m)) markers.push({ x: e.warning_distance_m, label: "warning", cls: "caution" });
      if (Number.isFinite(e.enforcement_distance_m)) markers.push({ x: e.enforcement_distance_m, label: "enforcement", cls: "violation" });
    }
    const curve = r.enforcement && r.enforcement.ok && Array.isArray(r.enforcement.data.curve) ? r.enforcement.data.curve : null;
    drawSpeed($(".speed-plot", li), p, markers, curve);
    drawCouplers($(".coupler-plot", li), p);

    const histogram = p.distribution && p.distribution.histogram;
    $(".histogram-figure", li).hidden = !histogram;
    if (histogram) drawHistogram($(".histogram-plot", li), p.distribution);
    const cylinders = cylinderSeries(p.trace);
    $(".cylinder-figure", li).hidden = !cylinders;
    if (cylinders) drawCylinders($(".cylinder-plot", li), p.trace.time_s, cylinders);
    if (!p.trace) notes.push("no trace in the answer: no speed curve");
    $(".notes", li).textContent = notes.join(" · ");
  }

  // ---- plots ----------------------------------------------------------------------------

  function frame(node, xlo, xhi, ylo, yhi, xlabel, ylabel) {
    clear(node);
    const [w, h] = node.getAttribute("viewBox").split(" ").slice(2).map(Number);
    const m = { l: 52, r: 12, t: 12, b: 34 };
    const sx = (x) => m.l + ((x - xlo) / (xhi - xlo || 1)) * (w - m.l - m.r);
    const sy = (y) => h - m.b - ((y - ylo) / (yhi - ylo || 1)) * (h - m.t - m.b);
    for (const x of ticks(xlo, xhi, 6)) {
      svg("line", { x1: sx(x), x2: sx(x), y1: m.t, y2: h - m.b, class: "grid" }, node);
      svgText(node, sx(x), h - m.b + 14, String(+x.toFixed(6)), { "text-anchor": "middle" });
    }
    for (const y of ticks(ylo, yhi, 5)) {
      svg("line", { x1: m.l, x2: w - m.r, y1: sy(y), y2: sy(y), class: "grid" }, node);
      svgText(node, m.l - 5, sy(y) + 4, String(+y.toFixed(6)), { "text-anchor": "end" });
    }
    svg("line", { x1: m.l, x2: w - m.r, y1: h - m.b, y2: h - m.b, class: "axis" }, node);
    svg("line", { x1: m.l, x2: m.l, y1: m.t, y2: h - m.b, class: "axis" }, node);
    svgText(node, (m.l + w - m.r) / 2, h - 4, xlabel, { "text-anchor": "middle", class: "label-muted" });
    svgText(node, 12, (m.t + h - m.b) / 2, ylabel, { "text-anchor": "middle", class: "label-muted", transform: "rotate(-90 12 " + (m.t + h - m.b) / 2 + ")" });
    return { sx, sy, w, h, m };
  }

  function drawSpeed(node, p, markers, curve) {
    const tr = p.trace;
    if (!tr || !Array.isArray(tr.distance_m) || tr.distance_m.length === 0) {
      clear(node);
      svgText(node, 210, 120, "no trace in the answer", { "text-anchor": "middle", class: "label-muted" });
      return;
    }
    const end = p.stopped ? p.stopping_distance_m : p.distance_travelled_m;
    // Markers far beyond the stop would squeeze the curve into a corner: they get an arrow.
    const near = markers.filter((mk) => mk.x >= 0 && mk.x <= 2.5 * end);
    const xhi = Math.max(end, ...near.map((mk) => mk.x)) * 1.08 || 1;
    const vmax = Math.max(p.initial_speed_kmh, ...tr.speed_kmh);
    const f = frame(node, 0, xhi, 0, vmax * 1.1, "distance from the brake request (m)", "speed (km/h)");
    if (curve && curve.length) {
      const pts = curve.filter((c) => Number.isFinite(c.braking_start_m) && c.braking_start_m <= xhi).map((c) => f.sx(c.braking_start_m) + "," + f.sy(c.speed_kmh)).join(" ");
      if (pts) svg("polyline", { points: pts, class: "curve marker violation", fill: "none" }, node);
    }
    const pts = tr.distance_m.map((x, i) => f.sx(x) + "," + f.sy(tr.speed_kmh[i])).join(" ");
    svg("polyline", { points: pts, class: "curve" }, node);
    if (p.stopped) {
      svg("circle", { cx: f.sx(end), cy: f.sy(0), r: 3.5, class: "curve", fill: "#1f5fa8" }, node);
      svgText(node, f.sx(end), f.sy(0) - 8, "stop " + fmt(end, 0) + " m", { "text-anchor": "middle" });
    }
    let row = 0;
    for (const mk of markers) {
      if (!Number.isFinite(mk.x)) continue;
      if (mk.x > xhi || mk.x < 0) {
        svgText(node, f.w - f.m.r - 2, f.m.t + 12 + 13 * row++, mk.label + " " + fmt(mk.x, 0) + " m " + (mk.x < 0 ? "←" : "→"), { "text-anchor": "end", class: mk.cls });
        continue;
      }
      svg("line", { x1: f.sx(mk.x), x2: f.sx(mk.x), y1: f.m.t, y2: f.h - f.m.b, class: "marker " + mk.cls }, node);
      svgText(node, f.sx(mk.x) - 3, f.m.t + 12 + 13 * row++, mk.label + " " + fmt(mk.x, 0) + " m", { "text-anchor": "end", class: mk.cls });
    }
  }

  function drawCouplers(node, p) {
    const env = Array.isArray(p.coupler_envelope) ? p.coupler_envelope : [];
    if (env.length === 0) {
      clear(node);
      svgText(node, 210, 120, "a single vehicle: no couplers", { "text-anchor": "middle", class: "label-muted" });
      return;
    }
    const draft = Math.max(1, ...env.map((c) => c.max_draft_kn));
    const buff = Math.max(1, ...env.map((c) => c.max_buff_kn));
    const f = frame(node, 0.5, env.length + 0.5, -buff * 1.1, draft * 1.1, "coupler, front to rear", "force (kN)");
    const width = Math.max(1, (f.sx(1.5) - f.sx(0.5)) * 0.35);
    for (const c of env) {
      const x = f.sx(c.coupler);
      svg("rect", { x: x - width, y: f.sy(0), width, height: Math.max(0, f.sy(-c.max_buff_kn) - f.sy(0)), class: "buff bar" }, node)
        .appendChild(document.createElementNS(SVG_NS, "title")).textContent = "coupler " + c.coupler + ": buff " + fmt(c.max_buff_kn, 1) + " kN";
      svg("rect", { x, y: f.sy(c.max_draft_kn), width, height: Math.max(0, f.sy(0) - f.sy(c.max_draft_kn)), class: "draft bar" }, node)
        .appendChild(document.createElementNS(SVG_NS, "title")).textContent = "coupler " + c.coupler + ": draft " + fmt(c.max_draft_kn, 1) + " kN";
    }
    svg("line", { x1: f.m.l, x2: f.w - f.m.r, y1: f.sy(0), y2: f.sy(0), class: "axis" }, node);
  }

  function drawHistogram(node, d) {
    const edges = d.histogram.edges_m || [];
    const counts = d.histogram.counts || [];
    if (edges.length < 2 || counts.length === 0) {
      clear(node);
      return;
    }
    const top = Math.max(1, ...counts);
    const f = frame(node, edges[0], edges[edges.length - 1], 0, top * 1.15, "stop location (m)", "samples");
    counts.forEach((c, i) => {
      svg("rect", { x: f.sx(edges[i]), y: f.sy(c), width: Math.max(0.5, f.sx(edges[i + 1]) - f.sx(edges[i]) - 1), height: f.sy(0) - f.sy(c), class: "buff" }, node);
    });
    let row = 0;
    for (const q of d.quantiles || []) {
      if (q.stopping_distance_m === null || !Number.isFinite(q.stopping_distance_m)) continue;
      const x = f.sx(q.stopping_distance_m);
      svg("line", { x1: x, x2: x, y1: f.m.t, y2: f.h - f.m.b, class: "marker caution" }, node);
      svgText(node, x + 3, f.m.t + 12 + 13 * row++, "P" + Math.round(q.p * 100) + " " + fmt(q.stopping_distance_m, 0) + " m", { class: "caution" });
    }
  }

  // The air brake's per-vehicle cylinder pressures, whatever the trace calls them: the first
  // series whose name mentions a cylinder and holds one row of numbers per sample.
  function cylinderSeries(tr) {
    if (!tr) return null;
    for (const [k, v] of Object.entries(tr)) {
      if (/cylinder/i.test(k) && Array.isArray(v) && v.length > 0 && Array.isArray(v[0]) && v[0].length > 0) return { name: k, rows: v };
    }
    return null;
  }

  function drawCylinders(node, time_s, series) {
    const rows = series.rows;
    const vehicles = rows[0].length;
    const tmax = Array.isArray(time_s) && time_s.length === rows.length ? time_s[time_s.length - 1] : rows.length - 1;
    const times = Array.isArray(time_s) && time_s.length === rows.length ? time_s : rows.map((_, i) => i);
    const pmax = Math.max(1, ...rows.map((r) => Math.max(...r)));
    const f = frame(node, 0, tmax || 1, 0.5, vehicles + 0.5, "time (s)", "vehicle, front at the bottom");
    const dx = Math.max(1, (f.sx(tmax) - f.sx(0)) / rows.length + 0.5);
    const dy = Math.max(1, f.sy(0.5) - f.sy(1.5));
    rows.forEach((r, i) => {
      r.forEach((pk, j) => {
        const level = Math.max(0, Math.min(1, pk / pmax));
        svg("rect", { x: f.sx(times[i]), y: f.sy(j + 1.5), width: dx, height: dy, fill: "rgb(" + Math.round(255 - 180 * level) + "," + Math.round(255 - 200 * level) + "," + Math.round(255 - 90 * level) + ")" }, node);
      });
    });
    svgText(node, f.w - f.m.r, f.m.t - 2, series.name + ": white 0, dark " + fmt(pmax, 0), { "text-anchor": "end", class: "label-muted" });
  }

  // The line at the brake request: the first train's front at 0, each follower behind the
  // rear of the train ahead by its gap. Train lengths count once the service reports them.
  function renderLine(line) {
    const node = $("#line-plot");
    clear(node);
    const fronts = [];
    state.results.forEach((r, i) => {
      if (i === 0) fronts.push(0);
      else {
        const ahead = state.results[i - 1];
        const length = ahead.prediction.ok && Number.isFinite(ahead.prediction.data.train_length_m) ? ahead.prediction.data.train_length_m : 0;
        fronts.push(fronts[i - 1] - length - r.train.gap);
      }
    });
    const reach = state.results.map((r, i) => fronts[i] + (r.prediction.ok ? (r.prediction.data.stopping_distance_m || r.prediction.data.distance_travelled_m) : 0));
    const lo = Math.min(...fronts, 0);
    const hi = Math.max(line.target, ...reach);
    const span = hi - lo || 1;
    const x0 = lo - span * 0.04;
    const x1 = hi + span * 0.04;
    const w = 1000;
    const sx = (x) => 20 + ((x - x0) / (x1 - x0)) * (w - 40);
    svg("line", { x1: sx(x0), x2: sx(x1), y1: 120, y2: 120, class: "axis" }, node);
    for (const x of ticks(x0, x1, 10)) {
      svg("line", { x1: sx(x), x2: sx(x), y1: 117, y2: 123, class: "axis" }, node);
      svgText(node, sx(x), 137, String(+x.toFixed(3)) + " m", { "text-anchor": "middle", class: "label-muted" });
    }
    svg("line", { x1: sx(line.target), x2: sx(line.target), y1: 8, y2: 120, class: "marker violation" }, node);
    svgText(node, sx(line.target) - 4, 16, "stop target", { "text-anchor": "end", class: "violation" });
    state.results.forEach((r, i) => {
      const cls = statusOf(r);
      const y = 30 + (i % 3) * 28;
      const x = sx(fronts[i]);
      svg("rect", { x, y: y - 4, width: Math.max(1, sx(reach[i]) - x), height: 8, class: cls, opacity: 0.35 }, node);
      svg("polygon", { points: (x - 7) + "," + (y - 7) + " " + (x + 3) + "," + y + " " + (x - 7) + "," + (y + 7), class: cls }, node);
      svg("line", { x1: x, x2: x, y1: y + 7, y2: 120, class: "grid" }, node);
      svgText(node, x + 6, y - 8, (i + 1) + ". " + r.train.name + " · " + cls, { class: cls });
    });
  }

  // ---- start ----------------------------------------------------------------------------

  function capabilityNote() {
    const missing = [];
    if (!state.caps.uncertaintyKeys) missing.push("the P95 stopping distance and the stop-location histogram (an `uncertainty` set on /predict)");
    if (!state.caps.enforcement) missing.push("warning and enforcement points toward a target (POST /enforcement)");
    missing.push("brake-cylinder pressures along the train (the air brake's trace), whenever an answer carries them");
    $("#capabilities").textContent = "Shown as soon as the service provides them, with no change to this page: " + missing.join("; ") + ". This service does not provide them yet.";
  }

  function loadDemo() {
    state.trains = DEMO_LINE.map((t) => Object.assign({ id: "t" + state.nextId++ }, t));
    buildTrainList();
  }

  async function start() {
    $("#line-form").addEventListener("submit", (e) => {
      e.preventDefault();
      let ok = true;
      $$("#trains > li").forEach((li, i) => { ok = readTrain(li, state.trains[i]) && ok; });
      if (ok) recompute();
    });
    $("#add-train").addEventListener("click", () => {
      const last = state.trains[state.trains.length - 1];
      const t = Object.assign({}, last || DEMO_LINE[0], { id: "t" + state.nextId, name: "New train " + state.nextId, gap: 1000 });
      state.nextId += 1;
      state.trains.push(t);
      buildTrainList();
      const card = cardOf(state.trains.length - 1);
      $("input", card).focus();
      recompute();
    });
    $("#reset-demo").addEventListener("click", () => {
      loadDemo();
      recompute();
    });
    loadDemo();
    await Promise.all([detectCapabilities(), serviceStatus()]);
    capabilityNote();
    await recompute();
  }

  start();
})();
