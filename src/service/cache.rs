//! The prediction cache: keyed by the SHA-256 of the canonical form of the *validated* scenario
//! (defaults filled in, units converted, field order fixed by the type) and [`MODEL_VERSION`],
//! so two spellings of one question share an entry. Concurrent identical requests share one
//! simulation (`try_get_with`); failures are never cached. Optional conservative quantization
//! rewrites the request before validation: speed up, μ down.
//!
//! With `cache.redis_url` set, a Redis shared by the replicas ([`shared`]) stands behind the
//! local cache: local, then Redis, then a simulation written through to both, with single
//! flight across replicas.

pub mod bounded_redis;
pub mod shared;

use super::configuration::{CacheSettings, QuantizeSettings};
use super::error::ServiceError;
use super::telemetry::names;
use crate::api::request::{AdhesionSpec, MAX_SPEED_KMH};
use crate::api::PredictRequest;
use crate::engine::vehicle::VehicleParams;
use crate::engine::{Prediction, Scenario, MODEL_VERSION};
use axum::extract::Request;
use axum::http::HeaderValue;
use axum::middleware::Next;
use axum::response::Response;
use moka::notification::RemovalCause;
use serde::{Deserialize, Serialize};
use shared::{Claim, SharedCache, SharedCacheError};
use std::cell::Cell;
use std::future::Future;
use std::sync::atomic::{AtomicU8, Ordering};
use std::sync::Arc;
use std::time::Duration;
use utoipa::ToSchema;

/// Whether an answer came from the cache.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize, utoipa::ToSchema)]
#[serde(rename_all = "snake_case")]
pub enum CacheStatus {
    /// Served from a cached or in-flight simulation.
    Hit,
    /// This request ran the simulation.
    Miss,
}

impl CacheStatus {
    /// `"hit"` or `"miss"`, as reported in the Prediction.
    pub fn as_str(self) -> &'static str {
        match self {
            CacheStatus::Hit => "hit",
            CacheStatus::Miss => "miss",
        }
    }
}

/// Where an answer came from, in more detail than [`CacheStatus`]: the `x-cache` header.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum CacheSource {
    /// This replica's cache, or a simulation of the same key in flight here.
    LocalHit,
    /// Redis: another replica's simulation (possibly waited for).
    SharedHit,
    /// This request ran the simulation.
    Miss,
}

impl CacheSource {
    /// The Prediction's `cache` field.
    pub fn status(self) -> CacheStatus {
        match self {
            CacheSource::LocalHit | CacheSource::SharedHit => CacheStatus::Hit,
            CacheSource::Miss => CacheStatus::Miss,
        }
    }

    /// `local-hit`, `shared-hit` or `miss`.
    pub fn as_str(self) -> &'static str {
        match self {
            CacheSource::LocalHit => "local-hit",
            CacheSource::SharedHit => "shared-hit",
            CacheSource::Miss => "miss",
        }
    }
}

/// Response header naming the [`CacheSource`] of a single prediction.
pub const CACHE_HEADER: &str = "x-cache";

tokio::task_local! {
    /// The source of the prediction the current request answered, for [`cache_header`].
    static ANSWER_SOURCE: Cell<Option<CacheSource>>;
}

/// Notes where the current request's prediction came from (nothing outside [`cache_header`]).
pub fn record_source(source: CacheSource) {
    let _ = ANSWER_SOURCE.try_with(|s| s.set(Some(source)));
}

/// Middleware for the routes that answer one prediction (`/predict`): sets [`CACHE_HEADER`]
/// from what [`record_source`] noted while the handler ran, without the handlers knowing.
pub async fn cache_header(req: Request, next: Next) -> Response {
    let (mut res, source) = ANSWER_SOURCE
        .scope(Cell::new(None), async {
            let res = next.run(req).await;
            (res, ANSWER_SOURCE.with(Cell::get))
        })
        .await;
    if let Some(source) = source {
        res.headers_mut().insert(CACHE_HEADER, HeaderValue::from_static(source.as_str()));
    }
    res
}

/// The canonical question a validated scenario asks: model version, the consist as runs of
/// identical vehicles, and every other field of the scenario in its `Debug` form (which
/// prints each `f64` exactly, shortest round-trip). Several KB for a long consist of
/// distinct vehicles, so it is not the key itself: [`CacheKey`] keys by its digest.
pub fn canonical_question(s: &Scenario) -> String {
    let mut runs: Vec<(usize, &VehicleParams)> = Vec::new();
    for v in &s.vehicles {
        match runs.last_mut() {
            Some((n, p)) if *p == v => *n += 1,
            _ => runs.push((1, v)),
        }
    }
    let mut rest = Scenario { vehicles: Vec::new(), ..s.clone() };
    // `auto` and the fidelity it resolves to run the same model: one answer, one key.
    rest.model.fidelity = s.fidelity();
    format!("{MODEL_VERSION}|{runs:?}|{rest:?}")
}

/// A cache key: the SHA-256 (64 hex digits) of the [`canonical_question`], with the question
/// itself, which the shared cache stores beside the value and checks on every read.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct CacheKey {
    digest: String,
    question: Arc<str>,
}

impl CacheKey {
    /// The key of a validated scenario.
    pub fn of(s: &Scenario) -> Self {
        Self::of_question(canonical_question(s))
    }

    /// The key of a canonical question.
    pub fn of_question(question: String) -> Self {
        use sha2::Digest;
        let hash = sha2::Sha256::digest(question.as_bytes());
        let mut digest = String::with_capacity(64);
        for b in hash {
            digest.push(char::from(HEX[usize::from(b >> 4)]));
            digest.push(char::from(HEX[usize::from(b & 0xf)]));
        }
        Self { digest, question: question.into() }
    }

    /// The digest: the local cache's key, and the Redis key's suffix.
    pub fn digest(&self) -> &str {
        &self.digest
    }

    /// The canonical question.
    pub fn question(&self) -> &str {
        &self.question
    }
}

const HEX: &[u8; 16] = b"0123456789abcdef";

/// Inputs actually simulated when quantization is on.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, ToSchema)]
pub struct SimulatedInputs {
    /// Speed simulated (km/h): the requested speed rounded up to the configured step.
    pub initial_speed_kmh: f64,
    /// Adhesion simulated: constant and tabulated μ rounded down to the configured step.
    pub adhesion: AdhesionSpec,
}

fn clean(x: f64) -> f64 {
    (x * 1e9).round() / 1e9
}

/// `x` rounded up to a multiple of `step` (never below `x`).
fn round_up(x: f64, step: f64) -> f64 {
    let n = x / step;
    let n = if (n - n.round()).abs() < 1e-9 { n.round() } else { n.ceil() };
    clean(n * step).max(x)
}

/// `x` rounded down to a multiple of `step` (never above `x`); `None` if that is zero.
fn round_down(x: f64, step: f64) -> Option<f64> {
    let n = x / step;
    let n = if (n - n.round()).abs() < 1e-9 { n.round() } else { n.floor() };
    let q = clean(n * step).min(x);
    (q > 0.0).then_some(q)
}

/// Rewrites the request conservatively: speed rounded up (capped at the speed bound), μ
/// rounded down (left alone where that would reach zero). Out-of-range values are left for
/// validation to reject. Returns what will be simulated.
pub fn quantize(req: &mut PredictRequest, q: &QuantizeSettings) -> SimulatedInputs {
    let v = req.initial_speed_kmh;
    if v.is_finite() && v > 0.0 && v <= MAX_SPEED_KMH {
        req.initial_speed_kmh = round_up(v, q.speed_step_kmh).min(MAX_SPEED_KMH);
    }
    let down =
        |mu: f64| if mu.is_finite() && mu > 0.0 && mu <= 1.0 { round_down(mu, q.mu_step).unwrap_or(mu) } else { mu };
    let a = &mut req.adhesion;
    if let Some(mu) = a.constant.as_mut() {
        *mu = down(*mu);
    }
    for rows in [a.by_time_s.as_mut(), a.by_distance_m.as_mut(), a.by_speed_kmh.as_mut()].into_iter().flatten() {
        for r in rows.iter_mut() {
            r[1] = down(r[1]);
        }
    }
    SimulatedInputs { initial_speed_kmh: req.initial_speed_kmh, adhesion: req.adhesion.clone() }
}

/// Approximate memory held by a cached prediction (bytes): traces dominate.
pub fn approx_bytes(p: &Prediction) -> u64 {
    let f = std::mem::size_of::<f64>() as u64;
    let axles: u64 = p.peak_normalized_creep_by_axle.iter().map(|v| v.len() as u64 * f + 24).sum();
    let couplers =
        p.coupler_envelope.len() as u64 * std::mem::size_of::<crate::engine::prediction::CouplerPeak>() as u64;
    let trace = p.trace.as_ref().map_or(0, |t| {
        let scalars: u64 = t.scalar_series().iter().map(|v| v.len() as u64 * f).sum();
        let forces: u64 = t.coupler_force_kn.iter().map(|v| v.len() as u64 * f + 24).sum();
        let cylinders: u64 = t.cylinder_kpa.iter().map(|v| v.len() as u64 * f + 24).sum();
        scalars + forces + cylinders
    });
    std::mem::size_of::<Prediction>() as u64 + 512 + axles + couplers + trace
}

/// The weight of a cache entry (KiB, rounded up): the prediction's [`approx_bytes`] plus its key
/// (a 64-digit digest), which is kept in memory alongside it.
pub fn entry_weight_kib(key: &str, p: &Prediction) -> u32 {
    u32::try_from((approx_bytes(p) + key.len() as u64).div_ceil(1024)).unwrap_or(u32::MAX)
}

/// A locally cached prediction; one fetched from Redis carries the time it had left there.
#[derive(Clone)]
struct Entry {
    prediction: Arc<Prediction>,
    ttl_left: Option<Duration>,
}

impl Entry {
    fn local(prediction: Prediction) -> Self {
        Self { prediction: Arc::new(prediction), ttl_left: None }
    }

    fn shared(s: shared::Shared) -> Self {
        Self { prediction: Arc::new(s.prediction), ttl_left: Some(s.ttl_left) }
    }
}

/// Expires an entry fetched from Redis when it expires there (the cache's `time_to_live`
/// bounds every entry anyway).
struct ExpireWithShared;

impl moka::Expiry<String, Entry> for ExpireWithShared {
    fn expire_after_create(&self, _key: &String, value: &Entry, _created_at: std::time::Instant) -> Option<Duration> {
        value.ttl_left
    }
}

/// The cache, or a pass-through when disabled.
#[derive(Clone)]
pub struct PredictionCache {
    inner: Option<moka::future::Cache<String, Entry>>,
    shared: Option<Arc<SharedCache>>,
}

/// What a miss's lookup did (`get_or_compute`'s bookkeeping).
const RAN_NOTHING: u8 = 0;
const FOUND_SHARED: u8 = 1;
const SIMULATED: u8 = 2;

/// The state of the shared cache, as `/readyz` reports it.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, ToSchema)]
#[serde(rename_all = "snake_case")]
pub enum SharedCacheState {
    /// No `cache.redis_url` (or the cache is disabled).
    Off,
    /// Redis answered the last call.
    Up,
    /// Redis failed the last call; requests skip it until it answers again.
    Down,
}

impl SharedCacheState {
    /// `off`, `up` or `down`.
    pub fn as_str(self) -> &'static str {
        match self {
            SharedCacheState::Off => "off",
            SharedCacheState::Up => "up",
            SharedCacheState::Down => "down",
        }
    }
}

/// How far an entry read from Redis is trusted, as `/readyz` reports it.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, ToSchema)]
#[serde(rename_all = "snake_case")]
pub enum SharedCacheIntegrity {
    /// No shared cache.
    Off,
    /// Entries carry an HMAC under `cache.redis_hmac_key`, checked on every read, with the
    /// question and model version.
    Hmac,
    /// No `cache.redis_hmac_key`: entries are checked against the question and model version
    /// only, so whoever can write to Redis can forge an answer. The shared cache is trusted.
    Trusted,
}

impl PredictionCache {
    /// How entries read from Redis are checked.
    pub fn shared_integrity(&self) -> SharedCacheIntegrity {
        match &self.shared {
            None => SharedCacheIntegrity::Off,
            Some(s) if s.authenticated() => SharedCacheIntegrity::Hmac,
            Some(_) => SharedCacheIntegrity::Trusted,
        }
    }

    /// Builds the cache from its settings; with `redis_url` set, the Redis client too (inside
    /// a tokio runtime; it connects lazily).
    pub fn new(s: &CacheSettings) -> Result<Self, SharedCacheError> {
        if !s.enabled {
            return Ok(Self { inner: None, shared: None });
        }
        let cache = moka::future::Cache::builder()
            // Weighed in KiB, so a few traced predictions cannot take all memory.
            .weigher(|key: &String, e: &Entry| entry_weight_kib(key, &e.prediction))
            .max_capacity(s.max_size_kib)
            .time_to_live(Duration::from_secs(s.ttl_s))
            .expire_after(ExpireWithShared)
            .eviction_listener(|_key, _value, cause| {
                let cause = match cause {
                    RemovalCause::Expired => "expired",
                    RemovalCause::Size => "size",
                    RemovalCause::Explicit | RemovalCause::Replaced => return,
                };
                metrics::counter!(names::CACHE_EVICTIONS, "cause" => cause).increment(1);
            })
            .build();
        let shared = if s.redis_url.is_empty() { None } else { Some(SharedCache::new(s)?) };
        Ok(Self { inner: Some(cache), shared })
    }

    /// Whether caching is on.
    pub fn enabled(&self) -> bool {
        self.inner.is_some()
    }

    /// The shared cache's state; with `probe`, after a PING (bounded by
    /// `cache.redis_timeout_ms`), so a Redis that came back is noticed without traffic.
    pub async fn shared_state(&self, probe: bool) -> SharedCacheState {
        let Some(shared) = &self.shared else { return SharedCacheState::Off };
        let up = if probe { shared.probe().await } else { shared.up() };
        if up {
            SharedCacheState::Up
        } else {
            SharedCacheState::Down
        }
    }

    /// Entries now cached (after running moka's pending maintenance, so evictions are counted).
    pub async fn entries(&self) -> u64 {
        match &self.inner {
            Some(c) => {
                c.run_pending_tasks().await;
                c.entry_count()
            }
            None => 0,
        }
    }

    /// The cached prediction for `key`, if there is one here or in Redis (counted as a hit; a
    /// shared one is then kept locally too). A simulation of that key still in flight, here or
    /// on another replica, is not waited for: `None`.
    pub async fn get(&self, key: &CacheKey) -> Option<(Arc<Prediction>, CacheSource)> {
        let cache = self.inner.as_ref()?;
        let found = match cache.get(key.digest()).await {
            Some(e) => {
                metrics::counter!(names::CACHE_LOCAL_HITS).increment(1);
                Some((e.prediction, CacheSource::LocalHit))
            }
            None => match &self.shared {
                Some(shared) => match shared.get(key).await {
                    Some(s) => {
                        let e = Entry::shared(s);
                        let p = e.prediction.clone();
                        cache.insert(key.digest().to_string(), e).await;
                        Some((p, CacheSource::SharedHit))
                    }
                    None => None,
                },
                None => None,
            },
        };
        if found.is_some() {
            metrics::counter!(names::CACHE_HITS).increment(1);
        }
        found
    }

    /// The cached prediction for `key` (here, or in Redis), or the result of `compute`, run
    /// once however many callers ask for the same key at the same time, here or, through the
    /// Redis lock, on other replicas. A result is written through to Redis. Errors are
    /// returned, not cached.
    pub async fn get_or_compute<F, Fut>(
        &self,
        key: CacheKey,
        compute: F,
    ) -> Result<(Arc<Prediction>, Option<CacheSource>), ServiceError>
    where
        F: FnOnce() -> Fut,
        Fut: Future<Output = Result<Prediction, ServiceError>>,
    {
        let Some(cache) = &self.inner else {
            return compute().await.map(|p| (Arc::new(p), None));
        };
        let outcome = AtomicU8::new(RAN_NOTHING);
        let shared = self.shared.as_ref();
        let result = cache
            .try_get_with_by_ref(key.digest(), async {
                let lock = match shared {
                    Some(s) => match s.claim(&key).await {
                        Claim::Found(s) => {
                            outcome.store(FOUND_SHARED, Ordering::SeqCst);
                            return Ok(Entry::shared(*s));
                        }
                        Claim::Owner(lock) => Some(lock),
                        Claim::Alone => None,
                    },
                    None => None,
                };
                outcome.store(SIMULATED, Ordering::SeqCst);
                let result = match &lock {
                    Some(lock) => {
                        tokio::select! {
                            r = compute() => r,
                            never = lock.keep_alive() => match never {},
                        }
                    }
                    None => compute().await,
                };
                if let (Ok(p), Some(s)) = (&result, shared) {
                    s.store(&key, p).await;
                }
                // After the store, so a replica waiting for this key finds the result, not a
                // free lock.
                if let Some(lock) = lock {
                    lock.release().await;
                }
                result.map(Entry::local)
            })
            .await;
        let source = match outcome.load(Ordering::SeqCst) {
            RAN_NOTHING => CacheSource::LocalHit,
            FOUND_SHARED => CacheSource::SharedHit,
            _ => CacheSource::Miss,
        };
        match source {
            CacheSource::LocalHit => metrics::counter!(names::CACHE_LOCAL_HITS).increment(1),
            CacheSource::SharedHit => {}
            CacheSource::Miss => metrics::counter!(names::CACHE_MISSES).increment(1),
        }
        if source != CacheSource::Miss {
            metrics::counter!(names::CACHE_HITS).increment(1);
        }
        result.map(|e| (e.prediction, Some(source))).map_err(|e| (*e).clone())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn request(v: serde_json::Value) -> PredictRequest {
        serde_json::from_value(v).unwrap()
    }

    fn base() -> serde_json::Value {
        serde_json::json!({
            "consist": [{"preset": "locomotive_sd90mac"}, {"preset": "wagon_loaded", "count": 2}],
            "initial_speed_kmh": 54.0,
            "adhesion": {"constant": 0.4},
            "braking": {"motor": "dc", "control": {"notch": 2}}
        })
    }

    #[test]
    fn respelled_requests_share_a_key_and_different_ones_do_not() {
        let canonical_key = |s: &Scenario| CacheKey::of(s);
        let a = request(base()).into_scenario().unwrap();
        let b = request(serde_json::json!({
            "braking": {"control": {"notch": 2}, "motor": "dc", "application_delay_s": 1.0},
            "adhesion": {"constant": 0.4},
            "initial_speed_kmh": 54,
            "consist": [{"preset": "locomotive_sd90mac", "count": 1}, {"preset": "wagon_loaded"},
                        {"preset": "wagon_loaded"}],
            "model": {"fidelity": "full", "solver": "implicit"}
        }))
        .into_scenario()
        .unwrap();
        assert_eq!(canonical_key(&a), canonical_key(&b));
        let mut v = base();
        v["initial_speed_kmh"] = serde_json::json!(54.000001);
        let c = request(v).into_scenario().unwrap();
        assert_ne!(canonical_key(&a), canonical_key(&c));
        let key = canonical_key(&a);
        assert!(key.question().starts_with(MODEL_VERSION));
        assert_eq!(key.digest().len(), 64);
        assert!(key.digest().bytes().all(|b| HEX.contains(&b)));
        // The digest of the question, not of anything else: a known SHA-256.
        assert_eq!(
            CacheKey::of_question("abc".into()).digest(),
            "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad"
        );
    }

    #[test]
    fn traces_weigh_in() {
        let plain = request(base()).into_scenario().unwrap();
        let mut v = base();
        v["output"] = serde_json::json!({"trace": true, "trace_interval_s": 0.1});
        let traced = request(v).into_scenario().unwrap();
        let budget = crate::engine::Budget::unlimited();
        let (a, b) =
            (crate::engine::predict(&plain, &budget).unwrap(), crate::engine::predict(&traced, &budget).unwrap());
        let samples = b.trace.as_ref().map_or(0, |t| t.time_s.len()) as u64;
        assert!(samples > 100);
        assert!(approx_bytes(&a) < 4096, "{}", approx_bytes(&a));
        assert!(approx_bytes(&b) >= approx_bytes(&a) + samples * 72);
        // Every number the trace holds is weighed: its scalar series, and a coupler force (and
        // a cylinder pressure) per vehicle and sample.
        let t = b.trace.as_ref().expect("a trace");
        let values: usize = t.scalar_series().iter().map(|v| v.len()).sum::<usize>()
            + t.coupler_force_kn.iter().chain(&t.cylinder_kpa).map(Vec::len).sum::<usize>();
        assert!(approx_bytes(&b) >= approx_bytes(&a) + 8 * values as u64, "{} values", values);
        // The key weighs in too: a digest, whatever the size of the question.
        let question = CacheKey::of(&plain);
        let key = question.digest();
        assert_eq!(key.len(), 64);
        assert_eq!(u64::from(entry_weight_kib(key, &a)), (approx_bytes(&a) + key.len() as u64).div_ceil(1024));
        assert!(entry_weight_kib(&"k".repeat(8192), &a) >= entry_weight_kib("", &a) + 8);
        eprintln!(
            "canonical question of the 3-car notch request: {} bytes (key {} bytes); prediction {} bytes",
            question.question().len(),
            key.len(),
            approx_bytes(&a)
        );
    }

    #[test]
    fn quantization_is_conservative() {
        let q = QuantizeSettings { enabled: true, speed_step_kmh: 5.0, mu_step: 0.05 };
        let mut v = base();
        v["initial_speed_kmh"] = serde_json::json!(51.2);
        v["adhesion"] = serde_json::json!({"constant": 0.33});
        let mut r = request(v);
        let s = quantize(&mut r, &q);
        assert_eq!(s.initial_speed_kmh, 55.0);
        assert_eq!(s.adhesion.constant, Some(0.3));
        // On-grid values stay put, despite binary fractions.
        let q = QuantizeSettings { enabled: true, speed_step_kmh: 1.0, mu_step: 0.01 };
        let mut r = request(base());
        r.adhesion.constant = Some(0.3);
        let s = quantize(&mut r, &q);
        assert_eq!((s.initial_speed_kmh, s.adhesion.constant), (54.0, Some(0.3)));
        // Never to zero, never above the bound, invalid input left for validation.
        let q = QuantizeSettings { enabled: true, speed_step_kmh: 7.0, mu_step: 0.1 };
        let mut r = request(base());
        r.initial_speed_kmh = 249.0;
        r.adhesion.constant = Some(0.05);
        let s = quantize(&mut r, &q);
        assert_eq!((s.initial_speed_kmh, s.adhesion.constant), (250.0, Some(0.05)));
        r.initial_speed_kmh = 300.0;
        assert_eq!(quantize(&mut r, &q).initial_speed_kmh, 300.0);
    }
}
