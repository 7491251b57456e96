//! Answers built and not yet taken by their clients. An answer is built whole (its size is
//! bounded before the run: `limits.max_trace_cells`), then handed to the connection in chunks
//! as the client reads; what a slow or absent reader leaves unsent is counted here, and while
//! the count is above `server.max_held_response_bytes` the simulation routes answer 503 instead
//! of building more. A dropped connection frees its answer at once.

use crate::service::error::ServiceError;
use crate::service::state::SharedState;
use crate::service::telemetry::names;
use axum::body::{Body, Bytes};
use axum::extract::{Request, State};
use axum::http::header::CONTENT_LENGTH;
use axum::http::HeaderValue;
use axum::middleware::Next;
use axum::response::{IntoResponse, Response};
use futures_util::StreamExt;
use std::convert::Infallible;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Arc;

/// Chunk an answer is handed to the connection in (bytes): small beside the bound, large
/// enough that a fast client costs no more than a handful of polls per megabyte.
const CHUNK_BYTES: usize = 64 * 1024;

/// The bytes of answers waiting for their readers, against the configured bound.
#[derive(Debug)]
pub struct HeldResponses {
    bytes: AtomicUsize,
    limit_bytes: usize,
}

impl HeldResponses {
    /// No answer held yet; new work is refused while more than `limit_bytes` are.
    pub fn new(limit_bytes: usize) -> Self {
        Self { bytes: AtomicUsize::new(0), limit_bytes }
    }

    /// Bytes of answers built and not yet handed to their connections.
    pub fn bytes(&self) -> usize {
        self.bytes.load(Ordering::Relaxed)
    }

    /// Refuses new work while the held answers are above the bound (counted as shed).
    pub fn admit(&self, retry_after_s: u64) -> Result<(), ServiceError> {
        let held_bytes = self.bytes();
        if held_bytes > self.limit_bytes {
            metrics::counter!(names::SHED).increment(1);
            return Err(ServiceError::ResponsesHeld { held_bytes, limit_bytes: self.limit_bytes, retry_after_s });
        }
        Ok(())
    }

    /// `body` as a response body that is counted until each chunk is taken by the connection,
    /// or until the connection drops it.
    pub fn hold(self: &Arc<Self>, body: Bytes) -> Body {
        let mut hold = Hold::new(self.clone(), body.len());
        let chunks =
            (0..body.len()).step_by(CHUNK_BYTES).map(move |at| body.slice(at..(at + CHUNK_BYTES).min(body.len())));
        Body::from_stream(futures_util::stream::iter(chunks).map(move |chunk| {
            hold.release(chunk.len());
            Ok::<_, Infallible>(chunk)
        }))
    }

    fn add(&self, n: usize) {
        let now = self.bytes.fetch_add(n, Ordering::Relaxed) + n;
        metrics::gauge!(names::RESPONSE_BYTES_HELD).set(now as f64);
    }

    fn sub(&self, n: usize) {
        let now = self.bytes.fetch_sub(n, Ordering::Relaxed) - n;
        metrics::gauge!(names::RESPONSE_BYTES_HELD).set(now as f64);
    }
}

/// One answer's unsent bytes: released chunk by chunk, and whatever is left when the body is
/// dropped (sent, or its connection gone).
struct Hold {
    held: Arc<HeldResponses>,
    remaining: usize,
}

impl Hold {
    fn new(held: Arc<HeldResponses>, n: usize) -> Self {
        held.add(n);
        Self { held, remaining: n }
    }

    fn release(&mut self, n: usize) {
        self.remaining -= n;
        self.held.sub(n);
    }
}

impl Drop for Hold {
    fn drop(&mut self) {
        self.held.sub(self.remaining);
    }
}

/// Middleware of the simulation routes: refuses new work while answers are held above the
/// bound, and counts each answer until its client has taken it.
pub async fn hold_responses(State(state): State<SharedState>, req: Request, next: Next) -> Response {
    if let Err(e) = state.held.admit(state.settings.pool.retry_after_s) {
        return e.into_response();
    }
    let (mut parts, body) = next.run(req).await.into_parts();
    // The answers of these routes are built whole (JSON), so collecting their body only moves
    // the bytes; a body that cannot be collected is a defect of the route.
    match axum::body::to_bytes(body, usize::MAX).await {
        Ok(bytes) => {
            parts.headers.insert(CONTENT_LENGTH, HeaderValue::from(bytes.len()));
            Response::from_parts(parts, state.held.hold(bytes))
        }
        Err(e) => ServiceError::Internal(format!("collecting an answer: {e}")).into_response(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use axum::body::to_bytes;

    #[tokio::test]
    async fn an_answer_is_held_until_sent_or_dropped() {
        let held = Arc::new(HeldResponses::new(100));
        let answer = Bytes::from(vec![7u8; 3 * CHUNK_BYTES + 5]);
        let body = held.hold(answer.clone());
        assert_eq!(held.bytes(), answer.len());
        assert!(held.admit(1).is_err(), "above the bound: new work refused");
        assert_eq!(to_bytes(body, usize::MAX).await.unwrap(), answer, "the same bytes, in chunks");
        assert_eq!(held.bytes(), 0);
        assert!(held.admit(1).is_ok());
        let unread = held.hold(answer);
        assert!(held.bytes() > 0);
        drop(unread);
        assert_eq!(held.bytes(), 0, "a dropped connection frees its answer");
    }
}
