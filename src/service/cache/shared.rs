//! The cache shared by replicas: a Redis behind each replica's local cache. An entry, under the
//! digest of the canonical question, holds the model version, the question itself and the JSON
//! of its [`Prediction`], authenticated by an HMAC-SHA-256 when `cache.redis_hmac_key` is set,
//! and is written with the cache's TTL. On read all of it is checked ([`Entry::open`]): an
//! entry for another question or model version, one that does not verify, or one larger than
//! `cache.redis_max_value_kib` is a miss, counted and never served. A replica about to
//! simulate takes a short-lived lock on the key (`SET NX PX`), so the same question asked of
//! several replicas at once runs one simulation; the others poll for its result, for a bounded
//! time.
//!
//! Redis is an optimisation, never a dependency: every call is bounded by
//! `cache.redis_timeout_ms`, any failure makes the request go on as if there were no Redis,
//! and while Redis is unavailable requests skip it (one of them tries again every
//! `cache.redis_retry_ms`). The change of state, not each failure, is logged.

use super::bounded_redis::BoundedConnection;
use super::CacheKey;
use crate::engine::{Prediction, MODEL_VERSION};
use crate::service::configuration::CacheSettings;
use crate::service::telemetry::names;
use hmac::{Hmac, Mac};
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

/// First line of every entry: the format, so a later one can change it.
const ENTRY_FORMAT: &str = "ptc-brake-entry-1";
/// Stands in the HMAC line of an entry written without a key.
const NO_MAC: &str = "-";

type HmacSha256 = Hmac<Sha256>;
use sha2::Sha256;

/// Why an entry read from Redis was not believed (the label of
/// `ptc_brake_cache_shared_rejected_total`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Rejection {
    /// Not an entry of this format (or not UTF-8, or a prediction that does not parse).
    Format,
    /// Written by another model version.
    ModelVersion,
    /// The answer to another question.
    Question,
    /// Its HMAC is missing or does not verify under this replica's key.
    Hmac,
    /// Longer than `cache.redis_max_value_kib`.
    TooLarge,
}

impl Rejection {
    const ALL: [Rejection; 5] =
        [Rejection::Format, Rejection::ModelVersion, Rejection::Question, Rejection::Hmac, Rejection::TooLarge];

    /// The metric label.
    pub fn as_str(self) -> &'static str {
        match self {
            Rejection::Format => "format",
            Rejection::ModelVersion => "model_version",
            Rejection::Question => "question",
            Rejection::Hmac => "hmac",
            Rejection::TooLarge => "too_large",
        }
    }
}

/// The entry format: five lines, `ENTRY_FORMAT`, the HMAC (hex, or `NO_MAC`), the model
/// version, the canonical question, the prediction's JSON. Neither the version nor the
/// question contains a newline (`Debug` escapes them; [`Entry::seal`] refuses otherwise), and
/// compact JSON has none, so the lines are unambiguous. The HMAC covers everything after its
/// own line.
pub struct Entry;

impl Entry {
    /// The bytes to store for `prediction_json`, the answer to `key`.
    pub fn seal(mac_key: Option<&[u8]>, key: &CacheKey, prediction_json: &[u8]) -> Option<Vec<u8>> {
        if key.question().contains('\n') || MODEL_VERSION.contains('\n') {
            return None;
        }
        let mut body = Vec::with_capacity(MODEL_VERSION.len() + key.question().len() + prediction_json.len() + 2);
        body.extend_from_slice(MODEL_VERSION.as_bytes());
        body.push(b'\n');
        body.extend_from_slice(key.question().as_bytes());
        body.push(b'\n');
        body.extend_from_slice(prediction_json);
        let mac = match mac_key {
            Some(k) => {
                let mut m = HmacSha256::new_from_slice(k).ok()?;
                m.update(&body);
                hex(&m.finalize().into_bytes())
            }
            None => NO_MAC.to_string(),
        };
        let mut out = Vec::with_capacity(ENTRY_FORMAT.len() + mac.len() + body.len() + 2);
        out.extend_from_slice(ENTRY_FORMAT.as_bytes());
        out.push(b'\n');
        out.extend_from_slice(mac.as_bytes());
        out.push(b'\n');
        out.extend_from_slice(&body);
        Some(out)
    }

    /// The prediction in `raw` if it is an entry for `key`, of this model version, and (with
    /// `mac_key`) authenticated by it.
    pub fn open(mac_key: Option<&[u8]>, key: &CacheKey, raw: &[u8]) -> Result<Prediction, Rejection> {
        let mut lines = raw.splitn(3, |b| *b == b'\n');
        let (Some(format), Some(mac), Some(body)) = (lines.next(), lines.next(), lines.next()) else {
            return Err(Rejection::Format);
        };
        if format != ENTRY_FORMAT.as_bytes() {
            return Err(Rejection::Format);
        }
        if let Some(k) = mac_key {
            let mut m = HmacSha256::new_from_slice(k).map_err(|_| Rejection::Hmac)?;
            m.update(body);
            let tag = unhex(mac).ok_or(Rejection::Hmac)?;
            // Constant-time comparison (hmac's own).
            m.verify_slice(&tag).map_err(|_| Rejection::Hmac)?;
        }
        let mut parts = body.splitn(3, |b| *b == b'\n');
        let (Some(version), Some(question), Some(json)) = (parts.next(), parts.next(), parts.next()) else {
            return Err(Rejection::Format);
        };
        if version != MODEL_VERSION.as_bytes() {
            return Err(Rejection::ModelVersion);
        }
        if question != key.question().as_bytes() {
            return Err(Rejection::Question);
        }
        serde_json::from_slice::<Prediction>(json).map_err(|_| Rejection::Format)
    }
}

fn hex(bytes: &[u8]) -> String {
    bytes.iter().map(|b| format!("{b:02x}")).collect()
}

fn unhex(text: &[u8]) -> Option<Vec<u8>> {
    if !text.len().is_multiple_of(2) {
        return None;
    }
    let digit = |c: u8| char::from(c).to_digit(16).and_then(|d| u8::try_from(d).ok());
    text.chunks(2).map(|p| Some(digit(p[0])? << 4 | digit(p[1])?)).collect()
}

/// Bytes a Redis reply may have beyond `cache.redis_max_value_kib` (the byte GETRANGE asks for
/// past the bound, and the lengths and integers of the replies beside it).
const REPLY_MARGIN_BYTES: usize = 1024;

/// Why the shared cache could not be set up.
#[derive(Debug, thiserror::Error)]
pub enum SharedCacheError {
    /// `cache.redis_url` is not a usable Redis URL.
    #[error("cache.redis_url: {0}")]
    Url(#[source] redis::RedisError),
    /// `cache.redis_url` names an address this client does not connect to (only TCP).
    #[error("cache.redis_url: {0}")]
    Address(String),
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
    conn: BoundedConnection,
    timeout: Duration,
    lock_ms: u64,
    wait: Duration,
    poll: Duration,
    ttl_ms: u64,
    max_value_bytes: usize,
    /// `cache.redis_hmac_key`'s bytes; `None`: entries are not authenticated (trusted Redis).
    mac_key: Option<Vec<u8>>,
    /// Whether each [`Rejection`] has been logged at WARN yet (the first of each is; the
    /// rest at DEBUG, the counter counting all).
    warned: [AtomicBool; 5],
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
        let max_value_bytes = usize::try_from(s.redis_max_value_kib.saturating_mul(1024)).unwrap_or(usize::MAX);
        // One connection attempt per call: the retries are ours (`redis_retry_ms`). Replies are
        // bounded as they arrive: the largest one asked for is a GETRANGE of one byte more than
        // an entry may have; the margin covers the small replies around it.
        let conn = BoundedConnection::new(&client, timeout, max_value_bytes.saturating_add(REPLY_MARGIN_BYTES))
            .map_err(SharedCacheError::Address)?;
        Ok(Arc::new(Self {
            conn,
            timeout,
            lock_ms: s.redis_lock_ms,
            wait: Duration::from_millis(s.redis_wait_ms),
            poll: Duration::from_millis(s.redis_poll_ms),
            ttl_ms: s.ttl_s.saturating_mul(1000).max(1),
            max_value_bytes,
            mac_key: (!s.redis_hmac_key.is_empty()).then(|| s.redis_hmac_key.expose().to_vec()),
            warned: Default::default(),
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

    /// Whether entries are authenticated (`cache.redis_hmac_key` is set).
    pub fn authenticated(&self) -> bool {
        self.mac_key.is_some()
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

    /// The shared entry for `key`, if Redis is available and has one that passes the checks
    /// of [`Entry::open`] (a hit or a miss, counted).
    pub async fn get(&self, key: &CacheKey) -> Option<Shared> {
        if !self.health.should_try() {
            return None;
        }
        let found = self.fetch(key).await.ok().flatten();
        count(found.is_some());
        found
    }

    /// The entry and its remaining time to live in Redis (one round trip: GETRANGE and PTTL).
    /// GETRANGE asks for one byte more than `redis_max_value_kib`, so Redis never sends more
    /// than that and an entry that long is known to be too large.
    async fn fetch(&self, key: &CacheKey) -> Result<Option<Shared>, Unavailable> {
        let entry = format!("{ENTRY_PREFIX}{}", key.digest());
        let mut pipe = redis::pipe();
        pipe.cmd("GETRANGE").arg(&entry).arg(0).arg(self.max_value_bytes).cmd("PTTL").arg(&entry);
        let mut conn = self.conn.clone();
        let (raw, pttl_ms): (Vec<u8>, i64) =
            self.bounded("get", async move { pipe.query_async(&mut conn).await }).await?;
        // GETRANGE answers an empty string for a missing key (and no entry is empty).
        if raw.is_empty() {
            return Ok(None);
        }
        let opened = if raw.len() > self.max_value_bytes {
            Err(Rejection::TooLarge)
        } else {
            Entry::open(self.mac_key.as_deref(), key, &raw)
        };
        let prediction = match opened {
            Ok(p) => p,
            Err(why) => {
                self.rejected(why);
                return Ok(None);
            }
        };
        // PTTL is -1 for an entry without expiry (not one of ours) and -2 if it just
        // expired between the two commands: then the full TTL, or nothing.
        let ttl_left = match u64::try_from(pttl_ms) {
            Ok(ms) => Duration::from_millis(ms),
            Err(_) if pttl_ms == -1 => Duration::from_millis(self.ttl_ms),
            Err(_) => return Ok(None),
        };
        Ok(Some(Shared { prediction, ttl_left }))
    }

    /// Counts an entry not believed; logs the first of each kind at WARN (an attack or a
    /// misconfigured replica floods no log), the rest at DEBUG.
    fn rejected(&self, why: Rejection) {
        metrics::counter!(names::CACHE_SHARED_REJECTED, "reason" => why.as_str()).increment(1);
        let i = Rejection::ALL.iter().position(|r| *r == why).unwrap_or(0);
        if !self.warned[i].swap(true, Ordering::Relaxed) {
            tracing::warn!(
                reason = why.as_str(),
                "shared cache: an entry in Redis failed its check and was treated as a miss \
                 (further ones of this kind are counted in ptc_brake_cache_shared_rejected_total, logged at debug)"
            );
        } else {
            tracing::debug!(reason = why.as_str(), "shared cache: entry rejected");
        }
    }

    /// Before simulating `key`: another replica's result, this replica's lock on the key, or
    /// neither (simulate alone). Waits at most `cache.redis_wait_ms` for a simulation another
    /// replica holds the lock for.
    pub async fn claim(self: &Arc<Self>, key: &CacheKey) -> Claim {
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
        let lock_key = format!("{LOCK_PREFIX}{}", key.digest());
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

    /// Writes a fresh result through to Redis with the cache's TTL, sealed by [`Entry::seal`]
    /// (not if Redis is unavailable, nor if the entry exceeds `cache.redis_max_value_kib`).
    pub async fn store(&self, key: &CacheKey, p: &Prediction) {
        if !self.health.should_try() {
            return;
        }
        let sealed = match serde_json::to_vec(p) {
            Ok(json) => Entry::seal(self.mac_key.as_deref(), key, &json),
            Err(e) => {
                tracing::debug!(error = %e, "shared cache: prediction not serializable, kept local");
                return;
            }
        };
        let Some(value) = sealed else {
            tracing::debug!("shared cache: entry could not be sealed, kept local");
            return;
        };
        if value.len() > self.max_value_bytes {
            metrics::counter!(names::CACHE_SHARED_TOO_LARGE).increment(1);
            return;
        }
        let mut set = redis::cmd("SET");
        set.arg(format!("{ENTRY_PREFIX}{}", key.digest())).arg(value).arg("PX").arg(self.ttl_ms);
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

/// Deletes the lock if it is still ours, unless Redis is unavailable (a call before this one
/// failed, say the store): then the lock lapses by itself within `redis_lock_ms`, and the
/// request pays no second timeout.
async fn release(shared: &SharedCache, lock_key: String, token: String) {
    if !shared.up() {
        return;
    }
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
    fn an_entry_is_believed_only_for_its_question_version_and_key() {
        let key = CacheKey::of_question(format!("{MODEL_VERSION}|question a"));
        let other = CacheKey::of_question(format!("{MODEL_VERSION}|question b"));
        let json = br#"{"not": "a prediction"}"#;
        let (k1, k2) = (b"0123456789abcdef0123456789abcdef".as_slice(), b"another key of thirty-two bytes!".as_slice());
        let sealed = Entry::seal(Some(k1), &key, json).unwrap();
        // Sealed well, but not a prediction: the checks pass and the parse fails.
        assert_eq!(Entry::open(Some(k1), &key, &sealed).err(), Some(Rejection::Format));
        assert_eq!(Entry::open(Some(k1), &other, &sealed).err(), Some(Rejection::Question));
        assert_eq!(Entry::open(Some(k2), &key, &sealed).err(), Some(Rejection::Hmac));
        let unsealed = Entry::seal(None, &key, json).unwrap();
        assert_eq!(Entry::open(Some(k1), &key, &unsealed).err(), Some(Rejection::Hmac), "no HMAC where one is due");
        // One flipped byte anywhere after the HMAC line.
        let mut forged = sealed.clone();
        let last = forged.len() - 2;
        forged[last] ^= 1;
        assert_eq!(Entry::open(Some(k1), &key, &forged).err(), Some(Rejection::Hmac));
        let old = String::from_utf8(unsealed.clone()).unwrap().replacen(MODEL_VERSION, "ptc-brake-0.0.0-m0", 1);
        assert_eq!(Entry::open(None, &key, old.as_bytes()).err(), Some(Rejection::ModelVersion));
        assert_eq!(Entry::open(None, &key, json).err(), Some(Rejection::Format), "the old format, bare JSON");
        assert!(Entry::seal(None, &CacheKey::of_question("a\nb".into()), json).is_none());
        assert_eq!(unhex(b"0aff"), Some(vec![0x0a, 0xff]));
        assert_eq!(unhex(b"0g"), None);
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
