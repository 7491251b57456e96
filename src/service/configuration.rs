//! Service settings: the embedded `config/default.toml`, then an optional file, then
//! `PTC_BRAKE__SECTION__KEY` environment variables, then command-line overrides.

use crate::api::request::Limits;
use serde::Deserialize;
use std::path::Path;
use std::time::Duration;

/// The documented defaults, compiled in so `ptc-brake serve` needs no file.
pub const DEFAULT_TOML: &str = include_str!("../../config/default.toml");

/// Shortest bearer token accepted in `auth.tokens` (bytes): short tokens are guessable.
pub const MIN_TOKEN_LEN: usize = 16;

/// Environment variable prefix; sections and keys are separated by `__`.
pub const ENV_PREFIX: &str = "PTC_BRAKE";

/// Why the settings could not be loaded.
#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    /// A source could not be read or parsed, or a key is unknown or mistyped.
    #[error("configuration: {0}")]
    Load(#[from] config::ConfigError),
    /// A value is out of range.
    #[error("configuration: {key}: {message}")]
    Invalid {
        /// Dotted key.
        key: &'static str,
        /// What is wrong.
        message: String,
    },
}

/// All settings.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Settings {
    /// Listener and lifecycle.
    pub server: ServerSettings,
    /// Request limits.
    pub limits: LimitSettings,
    /// Simulation worker pool and admission.
    pub pool: PoolSettings,
    /// Prediction cache.
    pub cache: CacheSettings,
    /// Train spacing.
    pub spacing: SpacingSettings,
    /// Logging.
    pub telemetry: TelemetrySettings,
    /// Optional bearer-token authentication.
    pub auth: AuthSettings,
}

/// `[server]`.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ServerSettings {
    /// Listen address, e.g. `127.0.0.1:8080`.
    pub bind: String,
    /// Whole-request wall-time limit (s).
    pub request_timeout_s: f64,
    /// Time allowed for a request body to arrive (s); a slower body answers 408.
    pub body_timeout_s: f64,
    /// Bound on draining in-flight requests at shutdown (s).
    pub shutdown_grace_s: f64,
    /// HTTP (tokio) worker threads; 0 = one per core.
    pub http_threads: usize,
    /// Time a client has to complete a request's headers (s), from a new connection or from
    /// the previous response on a kept-alive one; the connection is then closed.
    pub header_read_timeout_s: f64,
    /// Most connections open at once; past it new ones wait in the listen backlog.
    pub max_connections: usize,
    /// Bytes of answers built and not yet taken by their clients above which the simulation
    /// routes answer 503 (`crate::service::held`).
    pub max_held_response_bytes: usize,
}

/// `[limits]`.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LimitSettings {
    /// Largest request body (bytes).
    pub max_body_bytes: usize,
    /// Most vehicles per consist.
    pub max_vehicles: usize,
    /// Most locomotives per consist.
    pub max_locomotives: usize,
    /// Most trace samples.
    pub max_trace_points: usize,
    /// Most trace samples times vehicles (each sample holds a coupler force and a cylinder
    /// pressure per vehicle).
    pub max_trace_cells: usize,
    /// Most rows in a table.
    pub max_table_rows: usize,
    /// Most items in a batch.
    pub max_batch_items: usize,
    /// Most samples of one `uncertainty`.
    pub max_uncertainty_samples: usize,
}

/// `[pool]`.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PoolSettings {
    /// Worker threads; 0 = one per core.
    pub threads: usize,
    /// Admitted single simulations waiting beyond the running ones; at most
    /// [`Settings::max_queue`].
    pub queue: usize,
    /// Wall-time budget per simulation (ms).
    pub simulation_budget_ms: u64,
    /// `Retry-After` seconds on 503.
    pub retry_after_s: u64,
}

/// `[cache]`.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CacheSettings {
    /// Cache on or off.
    pub enabled: bool,
    /// Memory bound of the cached predictions (KiB, approximate).
    pub max_size_kib: u64,
    /// Time to live (s), of the local entries and of the shared ones in Redis.
    pub ttl_s: u64,
    /// Redis URL of the cache shared by replicas (`redis://host:port/db`); empty: no Redis.
    pub redis_url: String,
    /// Bound on each Redis call (ms); a call that takes longer counts as Redis unavailable.
    pub redis_timeout_ms: u64,
    /// While Redis is unavailable, how often one request tries it again (ms).
    pub redis_retry_ms: u64,
    /// Lifetime of the lock a replica takes while it simulates a shared key (ms); renewed every
    /// third of it while the simulation runs.
    pub redis_lock_ms: u64,
    /// Longest a request waits for another replica's simulation of the same key (ms).
    pub redis_wait_ms: u64,
    /// Interval between two looks for another replica's result while waiting (ms).
    pub redis_poll_ms: u64,
    /// Largest entry written to or read from Redis (KiB); larger ones stay local, or are a miss.
    pub redis_max_value_kib: u64,
    /// Shared key authenticating Redis entries (HMAC-SHA-256); empty: the shared cache is trusted.
    pub redis_hmac_key: Secret,
    /// Conservative quantization.
    pub quantize: QuantizeSettings,
}

/// A configured secret: deserialized from a string, never shown by `Debug`.
#[derive(Clone, Default, Deserialize, PartialEq, Eq)]
#[serde(transparent)]
pub struct Secret(String);

impl Secret {
    /// Wraps a secret (for tests and settings built in code).
    pub fn new(s: impl Into<String>) -> Self {
        Self(s.into())
    }

    /// The secret's bytes, for the one place that uses them.
    pub fn expose(&self) -> &[u8] {
        self.0.as_bytes()
    }

    /// Whether none is configured.
    pub fn is_empty(&self) -> bool {
        self.0.is_empty()
    }
}

impl From<&str> for Secret {
    fn from(s: &str) -> Self {
        Self::new(s)
    }
}

impl std::fmt::Debug for Secret {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(if self.0.is_empty() { "Secret(none)" } else { "Secret(redacted)" })
    }
}

/// Shortest `cache.redis_hmac_key` accepted (bytes): the HMAC is only as strong as its key.
pub const MIN_HMAC_KEY_LEN: usize = 32;

/// `[cache.quantize]`.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct QuantizeSettings {
    /// Quantization on or off.
    pub enabled: bool,
    /// Speed step (km/h); speeds are rounded up.
    pub speed_step_kmh: f64,
    /// μ step; μ is rounded down.
    pub mu_step: f64,
}

/// `[spacing]`.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SpacingSettings {
    /// Share of the required spacing below which the margin is a caution (-), in [0, 1]:
    /// beyond 1 every answer would be a caution, whatever the gap.
    pub caution_share: f64,
}

/// Log output format.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum LogFormat {
    /// Human-readable lines.
    Human,
    /// One JSON object per line.
    Json,
}

/// `[telemetry]`.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TelemetrySettings {
    /// Log format.
    pub format: LogFormat,
    /// tracing filter directives.
    pub filter: String,
}

/// `[auth]`.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AuthSettings {
    /// Accepted bearer tokens; empty: authentication off. Secrets: never shown by `Debug`.
    pub tokens: Vec<Secret>,
}

impl Settings {
    /// Defaults, then `file` (if any), then the environment.
    pub fn load(file: Option<&Path>) -> Result<Self, ConfigError> {
        Self::load_with_env(file, true)
    }

    /// The embedded defaults only (no file, no environment): what tests start from.
    pub fn defaults() -> Result<Self, ConfigError> {
        Self::load_with_env(None, false)
    }

    fn load_with_env(file: Option<&Path>, env: bool) -> Result<Self, ConfigError> {
        let mut b =
            config::Config::builder().add_source(config::File::from_str(DEFAULT_TOML, config::FileFormat::Toml));
        if let Some(f) = file {
            b = b.add_source(config::File::from(f).format(config::FileFormat::Toml).required(true));
        }
        if env {
            b = b.add_source(
                config::Environment::with_prefix(ENV_PREFIX)
                    .prefix_separator("__")
                    .separator("__")
                    .try_parsing(true)
                    .list_separator(",")
                    .with_list_parse_key("auth.tokens"),
            );
        }
        let s: Settings = b.build()?.try_deserialize()?;
        s.validate()?;
        Ok(s)
    }

    /// Checks ranges the types cannot express.
    pub fn validate(&self) -> Result<(), ConfigError> {
        let invalid = |key, message: &str| Err(ConfigError::Invalid { key, message: message.to_string() });
        if !(self.server.request_timeout_s.is_finite() && self.server.request_timeout_s > 0.0) {
            return invalid("server.request_timeout_s", "must be a positive number of seconds");
        }
        if !(self.server.body_timeout_s.is_finite()
            && self.server.body_timeout_s > 0.0
            && self.server.body_timeout_s < self.server.request_timeout_s)
        {
            return invalid("server.body_timeout_s", "must be a positive number of seconds below request_timeout_s");
        }
        if !(self.server.shutdown_grace_s.is_finite() && self.server.shutdown_grace_s >= 0.0) {
            return invalid("server.shutdown_grace_s", "must be a non-negative number of seconds");
        }
        if !(self.server.header_read_timeout_s.is_finite() && self.server.header_read_timeout_s > 0.0) {
            return invalid("server.header_read_timeout_s", "must be a positive number of seconds");
        }
        if !(1..=crate::service::listener::MAX_CONNECTIONS).contains(&self.server.max_connections) {
            return invalid("server.max_connections", "must be between 1 and 1048576");
        }
        if self.server.max_held_response_bytes == 0 {
            return invalid("server.max_held_response_bytes", "must be at least 1 byte");
        }
        if self.limits.max_batch_items == 0 {
            return invalid("limits.max_batch_items", "must be at least 1");
        }
        if self.limits.max_vehicles == 0 {
            return invalid("limits.max_vehicles", "must be at least 1");
        }
        if self.limits.max_locomotives == 0 {
            return invalid("limits.max_locomotives", "must be at least 1");
        }
        if self.pool.simulation_budget_ms == 0 {
            return invalid("pool.simulation_budget_ms", "must be at least 1");
        }
        let (budget_s, timeout_s) = (self.simulation_budget().as_secs_f64(), self.server.request_timeout_s);
        if budget_s > timeout_s {
            return invalid(
                "pool.simulation_budget_ms",
                &format!(
                    "must be at most server.request_timeout_s ({} s): a simulation would run on for {} s after its \
                     request had answered 504",
                    timeout_s,
                    budget_s - timeout_s
                ),
            );
        }
        let max_queue = self.max_queue();
        if self.pool.queue > max_queue {
            return invalid(
                "pool.queue",
                &format!(
                    "must be at most {max_queue} with {} worker threads, a {budget_s} s simulation budget and a \
                     {timeout_s} s request timeout (each place may hold a whole budget, so the last one queued \
                     would still be running when its request timed out), got {}",
                    self.worker_threads(),
                    self.pool.queue
                ),
            );
        }
        if self.limits.max_trace_cells == 0 {
            return invalid("limits.max_trace_cells", "must be at least 1");
        }
        let c = &self.cache;
        if !(c.redis_url.is_empty() || c.redis_url.starts_with("redis://")) {
            return invalid("cache.redis_url", "must be empty or a redis:// URL (TLS is not built in)");
        }
        for (key, v) in [
            ("cache.redis_timeout_ms", c.redis_timeout_ms),
            ("cache.redis_retry_ms", c.redis_retry_ms),
            ("cache.redis_lock_ms", c.redis_lock_ms),
            ("cache.redis_poll_ms", c.redis_poll_ms),
            ("cache.redis_max_value_kib", c.redis_max_value_kib),
        ] {
            if v == 0 {
                return invalid(key, "must be at least 1");
            }
        }
        if !c.redis_hmac_key.is_empty() && c.redis_hmac_key.expose().len() < MIN_HMAC_KEY_LEN {
            return invalid(
                "cache.redis_hmac_key",
                &format!("must be empty or at least {MIN_HMAC_KEY_LEN} bytes (a random secret shared by the replicas)"),
            );
        }
        let q = &self.cache.quantize;
        if !(q.speed_step_kmh.is_finite() && q.speed_step_kmh > 0.0) {
            return invalid("cache.quantize.speed_step_kmh", "must be positive");
        }
        if !(q.mu_step.is_finite() && q.mu_step > 0.0 && q.mu_step < 1.0) {
            return invalid("cache.quantize.mu_step", "must be in (0, 1)");
        }
        if !(0.0..=1.0).contains(&self.spacing.caution_share) {
            return invalid("spacing.caution_share", "must be a share between 0 and 1");
        }
        for t in &self.auth.tokens {
            if t.expose().len() < MIN_TOKEN_LEN {
                return invalid("auth.tokens", &format!("every token must have at least {MIN_TOKEN_LEN} characters"));
            }
            if !t.expose().iter().all(|b| b.is_ascii_graphic()) {
                return invalid("auth.tokens", "tokens may only contain visible ASCII characters (no spaces)");
            }
        }
        Ok(())
    }

    /// The request limits handed to [`crate::api::PredictRequest::into_scenario_with`].
    pub fn request_limits(&self) -> Limits {
        Limits {
            max_vehicles: self.limits.max_vehicles,
            max_locomotives: self.limits.max_locomotives,
            max_trace_points: self.limits.max_trace_points,
            max_trace_cells: self.limits.max_trace_cells,
            max_table_rows: self.limits.max_table_rows,
            max_uncertainty_samples: self.limits.max_uncertainty_samples,
        }
    }

    /// The most single simulations that may wait for a worker: each admitted simulation may
    /// run for its whole budget, so one queued behind `q` others on `t` threads starts within
    /// ⌈q/t⌉ budgets and ends within one more, which must fit in the request timeout:
    /// `t × (⌊timeout / budget⌋ − 1)`.
    pub fn max_queue(&self) -> usize {
        let budget_s = self.simulation_budget().as_secs_f64();
        let turns = (self.server.request_timeout_s / budget_s).floor() as usize;
        self.worker_threads() * turns.saturating_sub(1)
    }

    /// Worker threads after resolving 0 to the number of cores.
    pub fn worker_threads(&self) -> usize {
        if self.pool.threads == 0 {
            cores()
        } else {
            self.pool.threads
        }
    }

    /// HTTP worker threads after resolving 0 to the number of cores.
    pub fn http_threads(&self) -> usize {
        if self.server.http_threads == 0 {
            cores()
        } else {
            self.server.http_threads
        }
    }

    /// Whole-request timeout.
    pub fn request_timeout(&self) -> Duration {
        Duration::from_secs_f64(self.server.request_timeout_s)
    }

    /// Time allowed for a request body to arrive.
    pub fn body_timeout(&self) -> Duration {
        Duration::from_secs_f64(self.server.body_timeout_s)
    }

    /// The listener's bounds on connections.
    pub fn connection_limits(&self) -> crate::service::listener::ConnectionLimits {
        crate::service::listener::ConnectionLimits {
            header_read_timeout: Duration::from_secs_f64(self.server.header_read_timeout_s),
            max_connections: self.server.max_connections,
        }
    }

    /// Shutdown grace period.
    pub fn shutdown_grace(&self) -> Duration {
        Duration::from_secs_f64(self.server.shutdown_grace_s)
    }

    /// Per-simulation budget.
    pub fn simulation_budget(&self) -> Duration {
        Duration::from_millis(self.pool.simulation_budget_ms)
    }
}

/// Cores available to the process (its CPU affinity mask, e.g. under `taskset`), at least 1.
fn cores() -> usize {
    std::thread::available_parallelism().map(|n| n.get()).unwrap_or(1)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn embedded_defaults_load() {
        let s = Settings::defaults().unwrap();
        assert_eq!(s.server.bind, "127.0.0.1:8080");
        assert_eq!(s.limits.max_vehicles, 400);
        assert!(s.worker_threads() >= 1);
        assert!((s.spacing.caution_share - 0.1).abs() < 1e-12);
    }

    #[test]
    fn queued_work_must_finish_within_the_request_timeout() {
        let mut s = Settings::defaults().unwrap();
        s.pool.threads = 2;
        // 20 s budgets in a 60 s timeout: a place waits for at most two budgets, so two per thread.
        assert_eq!(s.max_queue(), 4);
        s.pool.queue = 4;
        assert!(s.validate().is_ok());
        s.pool.queue = 16;
        let e = s.validate().unwrap_err().to_string();
        assert!(e.contains("pool.queue") && e.contains("at most 4") && e.contains("got 16"), "{e}");
        s.pool.threads = 1;
        s.pool.queue = Settings::defaults().unwrap().pool.queue;
        assert!(s.validate().is_ok(), "the default queue fits one thread");
        s.pool.simulation_budget_ms = 90_000;
        let e = s.validate().unwrap_err().to_string();
        assert!(e.contains("pool.simulation_budget_ms") && e.contains("request_timeout_s"), "{e}");
    }

    #[test]
    fn a_file_overrides_and_unknown_keys_fail() {
        let dir = std::env::temp_dir().join(format!("ptc-brake-config-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let good = dir.join("good.toml");
        std::fs::write(&good, "[pool]\nthreads = 3\nqueue = 0\n").unwrap();
        let s = Settings::load_with_env(Some(&good), false).unwrap();
        assert_eq!((s.pool.threads, s.pool.queue), (3, 0));
        assert_eq!(s.pool.retry_after_s, 1, "untouched keys keep their defaults");
        let bad = dir.join("bad.toml");
        std::fs::write(&bad, "[pool]\nthreds = 3\n").unwrap();
        let e = Settings::load_with_env(Some(&bad), false).unwrap_err().to_string();
        assert!(e.contains("threds"), "{e}");
    }

    #[test]
    fn the_hmac_key_stays_out_of_debug_and_must_be_long() {
        let mut s = Settings::defaults().unwrap();
        assert!(s.cache.redis_hmac_key.is_empty(), "no key by default: the shared cache is trusted");
        let key = "k3y-that-must-never-appear-in-a-log-line";
        s.cache.redis_hmac_key = Secret::new(key);
        assert!(s.validate().is_ok());
        let shown = format!("{s:?}");
        assert!(!shown.contains(key) && shown.contains("Secret(redacted)"), "{shown}");
        s.cache.redis_hmac_key = Secret::new("short");
        let e = s.validate().unwrap_err().to_string();
        assert!(e.contains("cache.redis_hmac_key") && !e.contains("short"), "{e}");
    }

    #[test]
    fn bearer_tokens_stay_out_of_debug() {
        let mut s = Settings::defaults().unwrap();
        let token = "bearer-token-that-must-never-be-logged";
        s.auth.tokens = vec![token.into()];
        assert!(s.validate().is_ok());
        let shown = format!("{s:?}");
        assert!(!shown.contains(token) && shown.contains("Secret(redacted)"), "{shown}");
    }

    #[test]
    fn a_caution_share_is_a_share() {
        let mut s = Settings::defaults().unwrap();
        for bad in [5.0, -0.1, f64::NAN] {
            s.spacing.caution_share = bad;
            let e = s.validate().unwrap_err().to_string();
            assert!(e.contains("spacing.caution_share") && e.contains("between 0 and 1"), "{bad}: {e}");
        }
        s.spacing.caution_share = 1.0;
        assert!(s.validate().is_ok());
    }
}
