//! Logs (tracing, human or JSON), request ids, and Prometheus metrics.

use super::configuration::{LogFormat, TelemetrySettings};
use axum::extract::{MatchedPath, Request};
use axum::middleware::Next;
use axum::response::Response;
use metrics_exporter_prometheus::{Matcher, PrometheusBuilder, PrometheusHandle};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::OnceLock;
use std::time::Instant;
use tracing_subscriber::layer::SubscriberExt;
use tracing_subscriber::util::SubscriberInitExt;
use tracing_subscriber::EnvFilter;

/// Metric names, one place.
pub mod names {
    /// Counter: HTTP requests by route, method and status.
    pub const HTTP_REQUESTS: &str = "ptc_brake_http_requests_total";
    /// Histogram: HTTP request latency (s) by route, method and status.
    pub const HTTP_LATENCY_SECONDS: &str = "ptc_brake_http_request_duration_seconds";
    /// Counter: cache hits.
    pub const CACHE_HITS: &str = "ptc_brake_cache_hits_total";
    /// Counter: cache hits answered by this replica's own cache (or a simulation in flight
    /// here); the rest of `CACHE_HITS` came from Redis (`CACHE_SHARED_HITS`).
    pub const CACHE_LOCAL_HITS: &str = "ptc_brake_cache_local_hits_total";
    /// Counter: lookups in the shared (Redis) cache that found an entry.
    pub const CACHE_SHARED_HITS: &str = "ptc_brake_cache_shared_hits_total";
    /// Counter: lookups in the shared (Redis) cache that found none.
    pub const CACHE_SHARED_MISSES: &str = "ptc_brake_cache_shared_misses_total";
    /// Counter: failed Redis calls by operation (get, lock, extend, set, release, ping).
    pub const CACHE_SHARED_ERRORS: &str = "ptc_brake_cache_shared_errors_total";
    /// Counter: waits for another replica's simulation that ran out (this replica simulated).
    pub const CACHE_SHARED_WAIT_TIMEOUTS: &str = "ptc_brake_cache_shared_wait_timeouts_total";
    /// Counter: predictions kept out of Redis for their size.
    pub const CACHE_SHARED_TOO_LARGE: &str = "ptc_brake_cache_shared_too_large_total";
    /// Counter: entries read from Redis that failed their check (another question or model
    /// version, a bad HMAC, malformed, too large) and were treated as misses, by `reason`.
    pub const CACHE_SHARED_REJECTED: &str = "ptc_brake_cache_shared_rejected_total";
    /// Gauge: 1 while Redis answers, 0 while it does not (absent without `cache.redis_url`).
    pub const REDIS_UP: &str = "ptc_brake_redis_up";
    /// Counter: cache misses.
    pub const CACHE_MISSES: &str = "ptc_brake_cache_misses_total";
    /// Counter: cache evictions by cause (size, expired).
    pub const CACHE_EVICTIONS: &str = "ptc_brake_cache_evictions_total";
    /// Gauge: cached entries.
    pub const CACHE_ENTRIES: &str = "ptc_brake_cache_entries";
    /// Counter: simulations started.
    pub const SIMULATIONS: &str = "ptc_brake_simulations_total";
    /// Counter: samples of `uncertainty` requests answered by a simulation (not from the cache).
    pub const SAMPLES: &str = "ptc_brake_samples_total";
    /// Counter: of those samples, the ones screening left to the surrogate (not simulated).
    pub const SAMPLES_SCREENED_OUT: &str = "ptc_brake_samples_screened_out_total";
    /// Histogram: time from a job's submission to the pool (just after admission) to a worker
    /// starting it (s), by lane.
    pub const QUEUE_WAIT_SECONDS: &str = "ptc_brake_pool_queue_wait_seconds";
    /// Counter: jobs stopped (or never started) because nobody waited for their answer any
    /// more (the client went away or the request timed out), by lane.
    pub const CANCELLED: &str = "ptc_brake_pool_cancelled_total";
    /// Histogram: simulation wall time (s) by outcome.
    pub const SIMULATION_SECONDS: &str = "ptc_brake_simulation_duration_seconds";
    /// Gauge: simulations running.
    pub const POOL_BUSY: &str = "ptc_brake_pool_busy_slots";
    /// Gauge: admitted simulations waiting for a worker.
    pub const POOL_QUEUE_DEPTH: &str = "ptc_brake_pool_queue_depth";
    /// Gauge: worker threads.
    pub const POOL_THREADS: &str = "ptc_brake_pool_threads";
    /// Gauge: worker threads plus queue places.
    pub const POOL_CAPACITY: &str = "ptc_brake_pool_capacity";
    /// Counter: requests and batch items refused with 503.
    pub const SHED: &str = "ptc_brake_shed_total";
    /// Gauge: bytes of answers built and not yet taken by their clients.
    pub const RESPONSE_BYTES_HELD: &str = "ptc_brake_response_bytes_held";
}

/// Installs the global tracing subscriber (once per process; later calls do nothing).
/// `RUST_LOG`, when set, takes precedence over the configured filter.
pub fn init_tracing(t: &TelemetrySettings) {
    let filter = EnvFilter::try_from_default_env().unwrap_or_else(|_| EnvFilter::new(&t.filter));
    let registry = tracing_subscriber::registry().with(filter);
    let _ = match t.format {
        LogFormat::Human => {
            let ansi = std::io::IsTerminal::is_terminal(&std::io::stdout());
            registry.with(tracing_subscriber::fmt::layer().with_ansi(ansi)).try_init()
        }
        LogFormat::Json => registry.with(tracing_subscriber::fmt::layer().json().flatten_event(true)).try_init(),
    };
}

/// Samples a log line that can come once per request under attack or overload: at most one
/// line a second, which says how many were left out since the last (the metric beside it
/// stays exact).
pub struct LogSampler {
    last_s: AtomicU64,
    suppressed: AtomicU64,
}

impl LogSampler {
    /// A sampler that lets the first line through.
    pub const fn new() -> Self {
        Self { last_s: AtomicU64::new(u64::MAX), suppressed: AtomicU64::new(0) }
    }

    /// `Some(lines left out since the last one)` if this line should be logged.
    pub fn admit(&self) -> Option<u64> {
        let now_s = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map_or(0, |d| d.as_secs());
        let last = self.last_s.load(Ordering::Relaxed);
        if last != now_s && self.last_s.compare_exchange(last, now_s, Ordering::Relaxed, Ordering::Relaxed).is_ok() {
            Some(self.suppressed.swap(0, Ordering::Relaxed))
        } else {
            self.suppressed.fetch_add(1, Ordering::Relaxed);
            None
        }
    }
}

impl Default for LogSampler {
    fn default() -> Self {
        Self::new()
    }
}

/// The WARN of a shed request (503), one a second at most.
pub static SHED_LOG: LogSampler = LogSampler::new();

/// Longest client `x-request-id` kept (bytes).
pub const MAX_REQUEST_ID_LEN: usize = 64;

/// Whether a client's `x-request-id` may be kept and logged: 1 to 64 bytes of letters, digits
/// and `-_.:`, so it can neither forge a log line (newlines, quotes, braces, `=`) nor bloat one.
pub fn acceptable_request_id(id: &[u8]) -> bool {
    (1..=MAX_REQUEST_ID_LEN).contains(&id.len())
        && id.iter().all(|b| b.is_ascii_alphanumeric() || matches!(b, b'-' | b'_' | b'.' | b':'))
}

/// Middleware, before the request id is set: drops a client's `x-request-id` that
/// [`acceptable_request_id`] refuses, so a fresh one is generated in its place.
pub async fn drop_unsafe_request_id(mut req: Request, next: Next) -> Response {
    let refused = req.headers().get_all("x-request-id").iter().count() > 1
        || req.headers().get("x-request-id").is_some_and(|v| !acceptable_request_id(v.as_bytes()));
    if refused {
        req.headers_mut().remove("x-request-id");
    }
    next.run(req).await
}

static RECORDER: OnceLock<Option<PrometheusHandle>> = OnceLock::new();

const LATENCY_BUCKETS_S: &[f64] =
    &[0.0005, 0.001, 0.0025, 0.005, 0.01, 0.025, 0.05, 0.1, 0.25, 0.5, 1.0, 2.5, 5.0, 10.0, 30.0, 60.0];

/// How often the recorder's upkeep runs.
const UPKEEP_INTERVAL: std::time::Duration = std::time::Duration::from_secs(5);

/// The process-wide Prometheus recorder, installed on first use. `None` if another recorder
/// was installed first (the service then answers `/metrics` with an empty body).
///
/// The recorder keeps every histogram sample until its upkeep folds them into the buckets, so
/// without it memory grows with each request between two scrapes (resident memory grew by
/// 11.6 MiB over 635,000 unscraped cache hits, about 19 bytes each). A thread of its own (one per process, whatever runtime or
/// test is running) runs that upkeep every 5 s.
pub fn metrics_handle() -> Option<PrometheusHandle> {
    RECORDER
        .get_or_init(|| {
            let b = PrometheusBuilder::new()
                .set_buckets_for_metric(Matcher::Suffix("_seconds".to_string()), LATENCY_BUCKETS_S)
                .ok()?;
            match b.install_recorder() {
                Ok(h) => {
                    describe();
                    let upkeep = h.clone();
                    let spawned = std::thread::Builder::new().name("ptc-metrics".into()).spawn(move || loop {
                        std::thread::sleep(UPKEEP_INTERVAL);
                        upkeep.run_upkeep();
                    });
                    if let Err(e) = spawned {
                        tracing::warn!(error = %e, "metrics upkeep thread not started; /metrics scrapes do it");
                    }
                    Some(h)
                }
                Err(e) => {
                    tracing::warn!(error = %e, "metrics recorder not installed");
                    None
                }
            }
        })
        .clone()
}

fn describe() {
    use metrics::{describe_counter, describe_gauge, describe_histogram, Unit};
    describe_counter!(names::HTTP_REQUESTS, "HTTP requests by route, method and status");
    describe_histogram!(names::HTTP_LATENCY_SECONDS, Unit::Seconds, "HTTP request latency");
    describe_counter!(names::CACHE_HITS, "Prediction cache hits (including joined in-flight runs)");
    describe_counter!(names::CACHE_LOCAL_HITS, "Cache hits answered by this replica's own cache");
    describe_counter!(names::CACHE_SHARED_HITS, "Lookups in the shared Redis cache that found an entry");
    describe_counter!(names::CACHE_SHARED_MISSES, "Lookups in the shared Redis cache that found none");
    describe_counter!(names::CACHE_SHARED_ERRORS, "Failed Redis calls by operation");
    describe_counter!(
        names::CACHE_SHARED_WAIT_TIMEOUTS,
        "Waits for another replica's simulation that ran out (this replica simulated)"
    );
    describe_counter!(names::CACHE_SHARED_TOO_LARGE, "Predictions kept out of Redis for their size");
    describe_counter!(
        names::CACHE_SHARED_REJECTED,
        "Redis entries that failed their check (question, model version, HMAC, format, size), treated as misses"
    );
    describe_gauge!(names::REDIS_UP, "1 while the shared Redis cache answers, 0 while it does not");
    describe_counter!(names::CACHE_MISSES, "Prediction cache misses (a simulation was run)");
    describe_counter!(names::CACHE_EVICTIONS, "Prediction cache evictions by cause");
    describe_gauge!(names::CACHE_ENTRIES, "Cached predictions");
    describe_counter!(
        names::SIMULATIONS,
        "Simulations run, by the fidelity that ran them (each braking run of a job: a sampled prediction or an enforcement counts every run)"
    );
    describe_counter!(names::SAMPLES, "Samples of uncertainty requests answered by a simulation job");
    describe_counter!(names::SAMPLES_SCREENED_OUT, "Samples left to the screening surrogate (not simulated)");
    describe_histogram!(
        names::QUEUE_WAIT_SECONDS,
        Unit::Seconds,
        "Time from a job's admission to a worker starting it, by lane"
    );
    describe_counter!(names::CANCELLED, "Jobs cancelled because their client went away or timed out, by lane");
    describe_histogram!(
        names::SIMULATION_SECONDS,
        Unit::Seconds,
        "Job wall time by outcome (ok, budget, cancelled, error)"
    );
    describe_gauge!(names::POOL_BUSY, "Simulations running");
    describe_gauge!(names::POOL_QUEUE_DEPTH, "Admitted simulations waiting for a worker");
    describe_gauge!(names::POOL_THREADS, "Simulation worker threads");
    describe_gauge!(names::POOL_CAPACITY, "Places of the single-simulation lane: worker threads plus queue");
    describe_counter!(
        names::SHED,
        "Requests (and batch items) refused with 503 because the pool was full or answers were held"
    );
    describe_gauge!(names::RESPONSE_BYTES_HELD, "Bytes of answers built and not yet taken by their clients");
}

/// The `method` label: one of the standard methods, or `other`, so an invented method adds no
/// series (each did: 20,000 of them grew /metrics to 64.6 MB).
pub fn method_label(method: &axum::http::Method) -> &'static str {
    use axum::http::Method;
    match *method {
        Method::GET => "GET",
        Method::POST => "POST",
        Method::HEAD => "HEAD",
        Method::PUT => "PUT",
        Method::DELETE => "DELETE",
        Method::OPTIONS => "OPTIONS",
        Method::PATCH => "PATCH",
        Method::TRACE => "TRACE",
        Method::CONNECT => "CONNECT",
        _ => "other",
    }
}

/// Middleware: counts requests and records latency by matched route, method and status. The
/// route is the router's template (a fixed set) or `unmatched`, never the raw path; the
/// method is [`method_label`]'s.
pub async fn track_http(req: Request, next: Next) -> Response {
    let started = Instant::now();
    let route =
        req.extensions().get::<MatchedPath>().map(|m| m.as_str().to_string()).unwrap_or_else(|| "unmatched".into());
    let method = method_label(req.method()).to_string();
    let res = next.run(req).await;
    let status = res.status().as_u16().to_string();
    let labels = [("route", route), ("method", method), ("status", status)];
    metrics::counter!(names::HTTP_REQUESTS, &labels).increment(1);
    metrics::histogram!(names::HTTP_LATENCY_SECONDS, &labels).record(started.elapsed().as_secs_f64());
    res
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn invented_methods_share_one_label() {
        assert_eq!(method_label(&axum::http::Method::GET), "GET");
        for m in ["FOO", "GETX", "get", "X-ATTACK-0001"] {
            let m = axum::http::Method::from_bytes(m.as_bytes()).expect("a token");
            assert_eq!(method_label(&m), "other");
        }
    }

    #[test]
    fn request_ids_are_bounded_and_plain() {
        assert!(acceptable_request_id(b"4aee49c1-554b-4e94-a0d3-77c6e7a009ea"));
        assert!(acceptable_request_id(b"trace.span:01_ab"));
        for bad in [&b""[..], b"a b", b"x\nINFO forged", b"id=1}", b"\"q\"", &[b'a'; 65]] {
            assert!(!acceptable_request_id(bad), "{:?}", String::from_utf8_lossy(bad));
        }
    }

    #[test]
    fn a_flood_of_lines_logs_about_one_a_second() {
        let s = LogSampler::new();
        assert_eq!(s.admit(), Some(0), "the first one is logged");
        let admitted = (0..100_000).filter(|_| s.admit().is_some()).count();
        // A tight loop spans at most a second boundary or two on a loaded machine.
        assert!(admitted <= 3, "{admitted} of 100,000 logged");
    }
}
