//! The cache shared by replicas: a Redis behind each replica's local cache. Entries are the
//! JSON of a [`Prediction`] under the canonical request key (which begins with
//! [`crate::engine::MODEL_VERSION`]), written with the cache's TTL. A replica about to
//! simulate takes a short-lived lock on the key (`SET NX PX`), so the same question asked of
//! several replicas at once runs one simulation; the others poll for its result, for a bounded
//! time.
//!
//! Redis is an optimisation, never a dependency: every call is bounded by
//! `cache.redis_timeout_ms`, any failure makes the request go on as if there were no Redis,
//! and while Redis is unavailable requests skip it (one of them tries again every
//! `cache.redis_retry_ms`). The change of state, not each failure, is logged.

use crate::engine::Prediction;
use crate::service::configuration::CacheSettings;
use crate::service::telemetry::names;
use redis::aio::{ConnectionManager, ConnectionManagerConfig};
use std::hash::{BuildHasher, Hasher};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

/// Prefix of the prediction entries.
const ENTRY_PREFIX: &str = "ptc-brake:prediction:";
/// Prefix of the single-flight locks.
const LOCK_PREFIX: &str = "ptc-brake:lock:";
/// Deletes the lock only if it is still the one this replica took (it may have expired and
/// been taken by another).
const RELEASE_SCRIPT: &str =
    "if redis.call('get', KEYS[1]) == ARGV[1] then return redis.call('del', KEYS[1]) else return 0 end";

/// Extends the lock's life only if it is still the one this replica took.
const EXTEND_SCRIPT: &str =
    "if redis.call('get', KEYS[1]) == ARGV[1] then return redis.call('pexpire', KEYS[1], ARGV[2]) else return 0 end";

/// Why the shared cache could not be set up.
#[derive(Debug, thiserror::Error)]
pub enum SharedCacheError {
    /// `cache.redis_url` is not a usable Redis URL.
    #[error("cache.redis_url: {0}")]
    Url(#[source] redis::RedisError),
    /// The client could not be created (it needs a running tokio runtime).
    #[error("Redis client: {0}")]
    Client(#[source] redis::RedisError),
    /// Built outside a tokio runtime.
    #[error("the shared cache must be built inside a tokio runtime")]
    NoRuntime,
}

/// A prediction found in Redis, with the time it has left there: kept locally no longer, so
/// an entry lives `cache.ttl_s` from its simulation wherever it is cached.
pub struct Shared {
    /// The prediction.
    pub prediction: Prediction,
    /// Its remaining time to live in Redis.
    pub ttl_left: Duration,
}

/// What Redis said about a key this replica is about to simulate.
pub enum Claim {
    /// Another replica's result.
    Found(Box<Shared>),
    /// This replica holds the key's lock: simulate, [`SharedCache::store`], then release it.
    Owner(LockGuard),
    /// Redis is unavailable, or another replica's simulation did not finish within
    /// `cache.redis_wait_ms`: simulate without the lock.
    Alone,
}

/// Redis' state as this replica last saw it.
struct Health {
    up: AtomicBool,
    epoch: Instant,
    /// When a call last failed (ms since `epoch`).
    last_failure_ms: AtomicU64,
    retry_ms: u64,
}

impl Health {
    fn now_ms(&self) -> u64 {
        u64::try_from(self.epoch.elapsed().as_millis()).unwrap_or(u64::MAX)
    }

    /// Whether to call Redis now: always while it is up; while it is down, for one caller
    /// each `retry_ms`.
    fn should_try(&self) -> bool {
        if self.up.load(Ordering::SeqCst) {
            return true;
        }
        let last = self.last_failure_ms.load(Ordering::SeqCst);
        let now = self.now_ms();
        now.saturating_sub(last) >= self.retry_ms
            && self.last_failure_ms.compare_exchange(last, now, Ordering::SeqCst, Ordering::SeqCst).is_ok()
    }

    fn succeeded(&self) {
        if !self.up.swap(true, Ordering::SeqCst) {
            tracing::warn!("shared cache: Redis answers again; sharing resumes");
            metrics::gauge!(names::REDIS_UP).set(1.0);
        }
    }

    fn failed(&self, op: &'static str, error: &str) {
        self.last_failure_ms.store(self.now_ms(), Ordering::SeqCst);
        metrics::counter!(names::CACHE_SHARED_ERRORS, "op" => op).increment(1);
        if self.up.swap(false, Ordering::SeqCst) {
            tracing::warn!(
                op,
                error,
                "shared cache: Redis unavailable; answering from the local cache and simulations"
            );
            metrics::gauge!(names::REDIS_UP).set(0.0);
        }
    }
}

/// Counts a lookup in Redis (each request once, however often it polled).
fn count(hit: bool) {
    if hit {
        metrics::counter!(names::CACHE_SHARED_HITS).increment(1);
    } else {
        metrics::counter!(names::CACHE_SHARED_MISSES).increment(1);
    }
}

/// A failed or skipped Redis call (already counted and logged where it deserves it).
struct Unavailable;

/// The Redis client, its timeouts and its health.
pub struct SharedCache {
    conn: ConnectionManager,
    timeout: Duration,
    lock_ms: u64,
    wait: Duration,
    poll: Duration,
    ttl_ms: u64,
    max_value_bytes: usize,
    health: Health,
    /// Distinguishes this replica's locks from another's.
    token_seed: u64,
    tokens: AtomicU64,
}

impl SharedCache {
    /// A client for `s.redis_url` (which must not be empty). It connects lazily, so a Redis
    /// that is down at start does not stop the service.
    pub fn new(s: &CacheSettings) -> Result<Arc<Self>, SharedCacheError> {
        if tokio::runtime::Handle::try_current().is_err() {
            return Err(SharedCacheError::NoRuntime);
        }
        let client = redis::Client::open(s.redis_url.as_str()).map_err(SharedCacheError::Url)?;
        let timeout = Duration::from_millis(s.redis_timeout_ms);
        // One connection attempt per call: the retries are ours (`redis_retry_ms`), so no call
        // waits through the manager's own backoff.
        let config = ConnectionManagerConfig::new()
            .set_connection_timeout(Some(timeout))
            .set_response_timeout(Some(timeout))
            .set_number_of_retries(0);
        let conn = ConnectionManager::new_lazy_with_config(client, config).map_err(SharedCacheError::Client)?;
        Ok(Arc::new(Self {
            conn,
            timeout,
            lock_ms: s.redis_lock_ms,
            wait: Duration::from_millis(s.redis_wait_ms),
            poll: Duration::from_millis(s.redis_poll_ms),
            ttl_ms: s.ttl_s.saturating_mul(1000).max(1),
            max_value_bytes: usize::try_from(s.redis_max_value_kib.saturating_mul(1024)).unwrap_or(usize::MAX),
            health: Health {
                up: AtomicBool::new(true),
                epoch: Instant::now(),
                last_failure_ms: AtomicU64::new(0),
                retry_ms: s.redis_retry_ms,
            },
            token_seed: std::collections::hash_map::RandomState::new().build_hasher().finish(),
            tokens: AtomicU64::new(0),
        }))
    }

    /// Whether Redis answered the last call.
    pub fn up(&self) -> bool {
        self.health.up.load(Ordering::SeqCst)
    }

    /// PINGs Redis (bounded by the timeout) and records the outcome.
    pub async fn probe(&self) -> bool {
        let pong: Result<String, _> = self.call("ping", redis::cmd("PING")).await;
        let up = pong.is_ok() || self.up();
        metrics::gauge!(names::REDIS_UP).set(if up { 1.0 } else { 0.0 });
        up
    }

    /// One command, bounded by the timeout. Connection failures and timeouts mark Redis
    /// unavailable; an error reply (out of memory, say) is counted and logged at debug, since
    /// the connection itself is fine.
    async fn call<T: redis::FromRedisValue>(&self, op: &'static str, cmd: redis::Cmd) -> Result<T, Unavailable> {
        let mut conn = self.conn.clone();
        self.bounded(op, async move { cmd.query_async::<T>(&mut conn).await }).await
    }

    /// A call's outcome, bounded by the timeout and recorded in the health (see [`Self::call`]).
    async fn bounded<T>(
        &self,
        op: &'static str,
        call: impl std::future::Future<Output = redis::RedisResult<T>>,
    ) -> Result<T, Unavailable> {
        match tokio::time::timeout(self.timeout, call).await {
            Ok(Ok(v)) => {
                self.health.succeeded();
                Ok(v)
            }
            Ok(Err(e))
                if !(e.is_io_error()
                    || e.is_timeout()
                    || e.is_connection_dropped()
                    || e.is_connection_refusal()
                    || e.is_unrecoverable_error()) =>
            {
                metrics::counter!(names::CACHE_SHARED_ERRORS, "op" => op).increment(1);
                tracing::debug!(op, error = %e, "shared cache: Redis refused a command");
                Err(Unavailable)
            }
            Ok(Err(e)) => {
                self.health.failed(op, &e.to_string());
                Err(Unavailable)
            }
            Err(_) => {
                self.health.failed(op, &format!("no answer within {} ms", self.timeout.as_millis()));
                Err(Unavailable)
            }
        }
    }

    /// The shared entry for `key`, if Redis is available and has one (a hit or a miss,
    /// counted). An entry that does not parse (written by an incompatible build) is a miss.
    pub async fn get(&self, key: &str) -> Option<Shared> {
        if !self.health.should_try() {
            return None;
        }
        let found = self.fetch(key).await.ok().flatten();
        count(found.is_some());
        found
    }

    /// The entry and its remaining time to live in Redis (one round trip: GET and PTTL).
    async fn fetch(&self, key: &str) -> Result<Option<Shared>, Unavailable> {
        let entry = format!("{ENTRY_PREFIX}{key}");
        let mut pipe = redis::pipe();
        pipe.cmd("GET").arg(&entry).cmd("PTTL").arg(&entry);
        let mut conn = self.conn.clone();
        let (raw, pttl_ms): (Option<Vec<u8>>, i64) =
            self.bounded("get", async move { pipe.query_async(&mut conn).await }).await?;
        let found = raw.and_then(|bytes| match serde_json::from_slice::<Prediction>(&bytes) {
            Ok(prediction) => {
                // PTTL is -1 for an entry without expiry (not one of ours) and -2 if it just
                // expired between the two commands: then the full TTL, or nothing.
                let ttl_left = match u64::try_from(pttl_ms) {
                    Ok(ms) => Duration::from_millis(ms),
                    Err(_) if pttl_ms == -1 => Duration::from_millis(self.ttl_ms),
                    Err(_) => return None,
                };
                Some(Shared { prediction, ttl_left })
            }
            Err(e) => {
                tracing::debug!(error = %e, "shared cache: unreadable entry, treated as a miss");
                None
            }
        });
        Ok(found)
    }

    /// Before simulating `key`: another replica's result, this replica's lock on the key, or
    /// neither (simulate alone). Waits at most `cache.redis_wait_ms` for a simulation another
    /// replica holds the lock for.
    pub async fn claim(self: &Arc<Self>, key: &str) -> Claim {
        if !self.health.should_try() {
            return Claim::Alone;
        }
        match self.fetch(key).await {
            Ok(Some(p)) => {
                count(true);
                return Claim::Found(Box::new(p));
            }
            Ok(None) => count(false),
            Err(Unavailable) => return Claim::Alone,
        }
        let token = format!("{:016x}-{}", self.token_seed, self.tokens.fetch_add(1, Ordering::Relaxed));
        let lock_key = format!("{LOCK_PREFIX}{key}");
        let deadline = Instant::now() + self.wait;
        loop {
            let mut set = redis::cmd("SET");
            set.arg(&lock_key).arg(&token).arg("NX").arg("PX").arg(self.lock_ms);
            let taken: Option<String> = match self.call("lock", set).await {
                Ok(reply) => reply,
                Err(Unavailable) => return Claim::Alone,
            };
            if taken.is_some() {
                let guard = LockGuard { shared: Some(self.clone()), lock_key, token };
                // The previous holder may have stored its result between our look and our lock.
                return match self.fetch(key).await {
                    Ok(Some(p)) => {
                        guard.release().await;
                        count(true);
                        Claim::Found(Box::new(p))
                    }
                    Ok(None) => Claim::Owner(guard),
                    Err(Unavailable) => Claim::Alone,
                };
            }
            // Another replica is simulating this key: wait for its result, or for its lock to go
            // (it failed, or died and the lock expired), then try to take the lock ourselves.
            if Instant::now() + self.poll > deadline {
                metrics::counter!(names::CACHE_SHARED_WAIT_TIMEOUTS).increment(1);
                return Claim::Alone;
            }
            tokio::time::sleep(self.poll).await;
            match self.fetch(key).await {
                Ok(Some(p)) => {
                    count(true);
                    return Claim::Found(Box::new(p));
                }
                Ok(None) => {}
                Err(Unavailable) => return Claim::Alone,
            }
        }
    }

    /// Writes a fresh result through to Redis with the cache's TTL (not if Redis is
    /// unavailable, nor if its JSON exceeds `cache.redis_max_value_kib`).
    pub async fn store(&self, key: &str, p: &Prediction) {
        if !self.health.should_try() {
            return;
        }
        let json = match serde_json::to_vec(p) {
            Ok(j) => j,
            Err(e) => {
                tracing::debug!(error = %e, "shared cache: prediction not serializable, kept local");
                return;
            }
        };
        if json.len() > self.max_value_bytes {
            metrics::counter!(names::CACHE_SHARED_TOO_LARGE).increment(1);
            return;
        }
        let mut set = redis::cmd("SET");
        set.arg(format!("{ENTRY_PREFIX}{key}")).arg(json).arg("PX").arg(self.ttl_ms);
        let _: Result<(), Unavailable> = self.call("set", set).await;
    }
}

/// The lock on a key this replica simulates. Release it with [`LockGuard::release`]; if it is
/// dropped instead (the request was cancelled), a task releases it, so the other replicas
/// need not wait for it to expire.
pub struct LockGuard {
    shared: Option<Arc<SharedCache>>,
    lock_key: String,
    token: String,
}

impl LockGuard {
    /// Renews the lock every third of `cache.redis_lock_ms` for as long as it is polled (while
    /// this replica simulates), so the lock can be short-lived: if this replica dies or loses
    /// Redis, the lock lapses within `redis_lock_ms` and a waiting replica takes over.
    pub async fn keep_alive(&self) -> std::convert::Infallible {
        let Some(shared) = &self.shared else { return std::future::pending().await };
        let period = Duration::from_millis((shared.lock_ms / 3).max(1));
        loop {
            tokio::time::sleep(period).await;
            if shared.health.should_try() {
                let mut eval = redis::cmd("EVAL");
                eval.arg(EXTEND_SCRIPT).arg(1).arg(&self.lock_key).arg(&self.token).arg(shared.lock_ms);
                let _: Result<i64, Unavailable> = shared.call("extend", eval).await;
            }
        }
    }

    /// Deletes the lock if it is still ours.
    pub async fn release(mut self) {
        if let Some(shared) = self.shared.take() {
            release(&shared, std::mem::take(&mut self.lock_key), std::mem::take(&mut self.token)).await;
        }
    }
}

async fn release(shared: &SharedCache, lock_key: String, token: String) {
    let mut eval = redis::cmd("EVAL");
    eval.arg(RELEASE_SCRIPT).arg(1).arg(lock_key).arg(token);
    let _: Result<i64, Unavailable> = shared.call("release", eval).await;
}

impl Drop for LockGuard {
    fn drop(&mut self) {
        let Some(shared) = self.shared.take() else { return };
        let (lock_key, token) = (std::mem::take(&mut self.lock_key), std::mem::take(&mut self.token));
        if let Ok(handle) = tokio::runtime::Handle::try_current() {
            handle.spawn(async move { release(&shared, lock_key, token).await });
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::sync::Mutex;
    use tracing_subscriber::layer::{Context, SubscriberExt};
    use tracing_subscriber::Layer;

    /// Counts WARN events.
    #[derive(Clone, Default)]
    struct Warnings(Arc<Mutex<usize>>);

    impl<S: tracing::Subscriber> Layer<S> for Warnings {
        fn on_event(&self, event: &tracing::Event<'_>, _: Context<'_, S>) {
            if *event.metadata().level() == tracing::Level::WARN {
                if let Ok(mut n) = self.0.lock() {
                    *n += 1;
                }
            }
        }
    }

    fn health(retry_ms: u64) -> Health {
        Health { up: AtomicBool::new(true), epoch: Instant::now(), last_failure_ms: AtomicU64::new(0), retry_ms }
    }

    #[test]
    fn one_warning_when_redis_goes_and_one_when_it_comes_back() {
        let warnings = Warnings::default();
        let _guard = tracing::subscriber::set_default(tracing_subscriber::registry().with(warnings.clone()));
        // Another test's thread may have cached a callsite's interest as "never" while no
        // subscriber of its own was set; ask every callsite again now that this one is.
        tracing::callsite::rebuild_interest_cache();
        let h = health(60_000);
        let count = || warnings.0.lock().map(|n| *n).unwrap_or(0);
        for _ in 0..5 {
            h.failed("get", "refused");
        }
        assert_eq!(count(), 1, "five failures in a row: one WARN");
        for _ in 0..5 {
            h.succeeded();
        }
        assert_eq!(count(), 2, "back: one more");
        h.failed("get", "refused");
        h.failed("set", "refused");
        assert_eq!(count(), 3);
    }

    #[test]
    fn while_down_one_caller_per_interval_tries_again() {
        let h = health(60_000);
        assert!(h.should_try(), "up: always");
        h.failed("get", "refused");
        assert!(!h.should_try() && !h.should_try(), "down, within the interval: skipped");
        let h = health(1);
        h.failed("get", "refused");
        std::thread::sleep(Duration::from_millis(5));
        assert!(h.should_try(), "the interval has passed");
        assert!(!h.should_try(), "only one caller per interval");
        h.succeeded();
        assert!(h.should_try());
    }
}
