//! One error type for the whole service. Each variant names its HTTP status; the mapping to
//! an RFC 9457 `application/problem+json` body happens once, in [`ServiceError::problem`] and
//! the [`render_problems`] middleware, which adds the request id and the instance path.

use crate::api::{DecodeError, RequestError};
use crate::engine::EngineError;
use crate::service::telemetry::SHED_LOG;
use axum::extract::Request;
use axum::http::header::{CONTENT_TYPE, RETRY_AFTER, WWW_AUTHENTICATE};
use axum::http::{HeaderValue, StatusCode};
use axum::middleware::Next;
use axum::response::{IntoResponse, Response};
use serde::{Deserialize, Serialize};
use utoipa::ToSchema;

pub mod responses;

/// Media type of problem bodies.
pub const PROBLEM_JSON: &str = "application/problem+json";

/// An RFC 9457 problem details object.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, ToSchema)]
pub struct Problem {
    /// URI reference identifying the problem type.
    #[serde(rename = "type")]
    pub problem_type: String,
    /// Short summary of the problem type.
    pub title: String,
    /// HTTP status code.
    pub status: u16,
    /// What went wrong with this request; for invalid requests it names the field and bound.
    pub detail: String,
    /// The request path.
    #[serde(skip_serializing_if = "Option::is_none", default)]
    pub instance: Option<String>,
    /// The request id (also in the `x-request-id` response header).
    #[serde(skip_serializing_if = "Option::is_none", default)]
    pub request_id: Option<String>,
    /// Dotted path of the offending request field, for 400 and 422 (empty: the body as a whole).
    #[serde(skip_serializing_if = "Option::is_none", default)]
    pub field: Option<String>,
    /// Seconds to wait before retrying, for 503 when the pool is full (the `Retry-After`
    /// header's value; also on a batch item refused for that reason).
    #[serde(skip_serializing_if = "Option::is_none", default)]
    pub retry_after_s: Option<u64>,
}

/// Everything a request can fail with.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum ServiceError {
    /// 400: the body or query is not well-formed (bad JSON, wrong type, unknown field).
    #[error("{0}")]
    BadRequest(DecodeError),
    /// 415: the body is not declared as JSON.
    #[error("the body must be declared as JSON (content-type: application/json), got {}", got.as_deref().unwrap_or("no content-type"))]
    UnsupportedMediaType {
        /// The content type sent, if any.
        got: Option<String>,
    },
    /// 408: the body did not arrive in time.
    #[error("the request body did not arrive within {timeout_s} s")]
    BodyTimeout {
        /// The limit (s), `server.body_timeout_s`.
        timeout_s: f64,
    },
    /// 422: well-formed, but no physical sense (a bound broken).
    #[error("{0}")]
    Invalid(RequestError),
    /// 413: the body exceeds the configured limit.
    #[error("request body larger than {limit_bytes} bytes")]
    PayloadTooLarge {
        /// The limit (bytes).
        limit_bytes: usize,
    },
    /// 401: bearer-token authentication is on and the request has no valid token.
    #[error("{0}")]
    Unauthorized(String),
    /// 404: no such resource.
    #[error("no such resource")]
    NotFound,
    /// 405: the resource exists but not with this method.
    #[error("method not allowed on this resource")]
    MethodNotAllowed,
    /// 503: every place of the request's lane of the pool is taken.
    #[error("every simulation slot and queue place is taken (capacity {capacity}); retry in {retry_after_s} s")]
    Overloaded {
        /// Slots plus queue places.
        capacity: usize,
        /// Seconds for `Retry-After`.
        retry_after_s: u64,
    },
    /// 503: answers already built wait for their readers beyond the configured bound.
    #[error("{held_bytes} bytes of answers are waiting for their clients to read them (bound {limit_bytes}, server.max_held_response_bytes); retry in {retry_after_s} s")]
    ResponsesHeld {
        /// Bytes held now.
        held_bytes: usize,
        /// The bound.
        limit_bytes: usize,
        /// Seconds for `Retry-After`.
        retry_after_s: u64,
    },
    /// 503 from `/readyz`: draining for shutdown.
    #[error("{0}")]
    NotReady(String),
    /// 504: the simulation ran out of its wall-time budget.
    #[error("{0}")]
    SimulationBudget(String),
    /// 504: the whole request ran out of time.
    #[error("the request took longer than the configured limit")]
    RequestTimeout,
    /// 500: a defect; the details are logged, not sent.
    #[error("internal error: {0}")]
    Internal(String),
}

impl ServiceError {
    /// The same error for a request nested under `prefix`: a 422's field path gains the
    /// prefix ([`RequestError::within`]); other errors are unchanged.
    pub fn within(self, prefix: &str) -> ServiceError {
        match self {
            ServiceError::Invalid(r) => ServiceError::Invalid(r.within(prefix)),
            other => other,
        }
    }

    /// The HTTP status of this error.
    pub fn status(&self) -> StatusCode {
        match self {
            ServiceError::BadRequest(_) => StatusCode::BAD_REQUEST,
            ServiceError::UnsupportedMediaType { .. } => StatusCode::UNSUPPORTED_MEDIA_TYPE,
            ServiceError::BodyTimeout { .. } => StatusCode::REQUEST_TIMEOUT,
            ServiceError::Invalid(_) => StatusCode::UNPROCESSABLE_ENTITY,
            ServiceError::PayloadTooLarge { .. } => StatusCode::PAYLOAD_TOO_LARGE,
            ServiceError::Unauthorized(_) => StatusCode::UNAUTHORIZED,
            ServiceError::NotFound => StatusCode::NOT_FOUND,
            ServiceError::MethodNotAllowed => StatusCode::METHOD_NOT_ALLOWED,
            ServiceError::Overloaded { .. } | ServiceError::ResponsesHeld { .. } | ServiceError::NotReady(_) => {
                StatusCode::SERVICE_UNAVAILABLE
            }
            ServiceError::SimulationBudget(_) | ServiceError::RequestTimeout => StatusCode::GATEWAY_TIMEOUT,
            ServiceError::Internal(_) => StatusCode::INTERNAL_SERVER_ERROR,
        }
    }

    fn slug_and_title(&self) -> (&'static str, &'static str) {
        match self {
            ServiceError::BadRequest(_) => ("malformed-request", "Malformed request"),
            ServiceError::UnsupportedMediaType { .. } => ("unsupported-media-type", "Body is not JSON"),
            ServiceError::BodyTimeout { .. } => ("body-timeout", "Request body timed out"),
            ServiceError::Invalid(_) => ("invalid-request", "Request makes no physical sense"),
            ServiceError::PayloadTooLarge { .. } => ("payload-too-large", "Request body too large"),
            ServiceError::Unauthorized(_) => ("unauthorized", "Authentication required"),
            ServiceError::NotFound => ("not-found", "Not found"),
            ServiceError::MethodNotAllowed => ("method-not-allowed", "Method not allowed"),
            ServiceError::Overloaded { .. } => ("overloaded", "Simulation pool full"),
            ServiceError::ResponsesHeld { .. } => ("responses-held", "Answers waiting for their readers"),
            ServiceError::NotReady(_) => ("not-ready", "Not ready"),
            ServiceError::SimulationBudget(_) => ("simulation-budget", "Simulation exceeded its wall-time budget"),
            ServiceError::RequestTimeout => ("request-timeout", "Request timed out"),
            ServiceError::Internal(_) => ("internal", "Internal error"),
        }
    }

    /// The problem body, without instance and request id (added by [`render_problems`]).
    pub fn problem(&self) -> Problem {
        let (slug, title) = self.slug_and_title();
        let detail = match self {
            // Internal details go to the log only.
            ServiceError::Internal(_) => "an internal error occurred; it has been logged".to_string(),
            other => other.to_string(),
        };
        Problem {
            problem_type: format!("/problems/{slug}"),
            title: title.to_string(),
            status: self.status().as_u16(),
            detail,
            instance: None,
            request_id: None,
            field: match self {
                ServiceError::Invalid(e) => Some(e.field.clone()),
                ServiceError::BadRequest(e) => Some(e.field.clone()),
                _ => None,
            },
            retry_after_s: match self {
                ServiceError::Overloaded { retry_after_s, .. } | ServiceError::ResponsesHeld { retry_after_s, .. } => {
                    Some(*retry_after_s)
                }
                _ => None,
            },
        }
    }
}

impl From<RequestError> for ServiceError {
    fn from(e: RequestError) -> Self {
        ServiceError::Invalid(e)
    }
}

impl From<EngineError> for ServiceError {
    fn from(e: EngineError) -> Self {
        match e {
            EngineError::Budget { .. } => ServiceError::SimulationBudget(e.to_string()),
            EngineError::Solver(s) => ServiceError::Internal(format!("solver: {s}")),
        }
    }
}

/// A problem waiting for [`render_problems`] to add request id and instance.
#[derive(Clone, Debug)]
pub struct PendingProblem(pub Problem);

impl ServiceError {
    /// Logs this error once, at the level it deserves: ERROR for a defect, WARN for shedding
    /// and timeouts, DEBUG for the client's own mistakes and readiness refusals. This is the
    /// only log line of a failed request beside the request span's INFO line (the trace
    /// layer's failure log is off: see [`crate::service::startup::with_layers`]).
    pub fn log(&self) {
        match self {
            ServiceError::Internal(d) => tracing::error!(detail = %d, "internal error"),
            ServiceError::SimulationBudget(d) => tracing::warn!(detail = %d, "simulation budget exceeded"),
            // Under overload this would be one line per refused request: sampled (the
            // `ptc_brake_shed_total` counter stays exact).
            ServiceError::Overloaded { .. } | ServiceError::ResponsesHeld { .. } => {
                let why = match self {
                    ServiceError::Overloaded { .. } => "simulation pool full",
                    _ => "answers held for slow readers",
                };
                match SHED_LOG.admit() {
                    Some(0) => tracing::warn!("shedding: {why}"),
                    Some(suppressed) => {
                        tracing::warn!(suppressed, "shedding: {why} (and {suppressed} more since the last line)")
                    }
                    None => tracing::debug!("shedding: {why}"),
                }
            }
            ServiceError::RequestTimeout => tracing::warn!("request timed out"),
            other => tracing::debug!(error = %other, "request rejected"),
        }
    }
}

impl IntoResponse for ServiceError {
    fn into_response(self) -> Response {
        self.log();
        let mut res = self.status().into_response();
        if let ServiceError::Overloaded { retry_after_s, .. } | ServiceError::ResponsesHeld { retry_after_s, .. } =
            &self
        {
            res.headers_mut().insert(RETRY_AFTER, HeaderValue::from(*retry_after_s));
        }
        if let ServiceError::Unauthorized(_) = &self {
            res.headers_mut().insert(WWW_AUTHENTICATE, HeaderValue::from_static("Bearer"));
        }
        res.extensions_mut().insert(PendingProblem(self.problem()));
        res
    }
}

/// Serializes a problem as an `application/problem+json` response with the given status.
pub fn problem_response(status: StatusCode, problem: &Problem) -> Response {
    let body = serde_json::to_vec(problem).unwrap_or_else(|_| b"{}".to_vec());
    let mut res = (status, body).into_response();
    res.headers_mut().insert(CONTENT_TYPE, HeaderValue::from_static(PROBLEM_JSON));
    res
}

/// Middleware: renders [`PendingProblem`]s with the request id and path, and turns any other
/// error response without a problem body (from a timeout, panic or framework layer) into one.
pub async fn render_problems(req: Request, next: Next) -> Response {
    let request_id = req.headers().get("x-request-id").and_then(|v| v.to_str().ok()).map(str::to_string);
    let instance = req.uri().path().to_string();
    let res = next.run(req).await;
    let status = res.status();
    let pending = res.extensions().get::<PendingProblem>().cloned();
    let problem = match pending {
        Some(PendingProblem(p)) => p,
        None if status.is_client_error() || status.is_server_error() => {
            let is_problem = res
                .headers()
                .get(CONTENT_TYPE)
                .and_then(|v| v.to_str().ok())
                .is_some_and(|v| v.starts_with(PROBLEM_JSON));
            if is_problem {
                return res;
            }
            let e = match status {
                StatusCode::NOT_FOUND => ServiceError::NotFound,
                StatusCode::METHOD_NOT_ALLOWED => ServiceError::MethodNotAllowed,
                StatusCode::GATEWAY_TIMEOUT | StatusCode::REQUEST_TIMEOUT => ServiceError::RequestTimeout,
                // A framework refusal of the request itself (a path that is not UTF-8 once
                // percent-decoded, say): the client's mistake, not an internal error.
                s if s.is_client_error() => ServiceError::BadRequest(DecodeError {
                    field: "path".into(),
                    message: format!("the request was refused ({s}): malformed path or query"),
                }),
                _ => ServiceError::Internal(format!("framework answered {status}")),
            };
            // Not a ServiceError's response, so not logged yet (e.g. the request timeout).
            e.log();
            let mut p = e.problem();
            p.status = status.as_u16();
            p
        }
        None => return res,
    };
    let (mut parts, _) = res.into_parts();
    let mut out = problem_response(status, &Problem { instance: Some(instance), request_id, ..problem });
    // Keep headers such as Retry-After and Allow (every value of repeated ones).
    let mut name = None;
    for (k, v) in parts.headers.drain() {
        if k.is_some() {
            name = k;
        }
        if let Some(k) = &name {
            if k != CONTENT_TYPE && k != axum::http::header::CONTENT_LENGTH {
                out.headers_mut().append(k.clone(), v);
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn statuses_are_named_by_the_variants() {
        let cases = [
            (ServiceError::BadRequest(DecodeError { field: "f".into(), message: "m".into() }), 400),
            (ServiceError::UnsupportedMediaType { got: None }, 415),
            (ServiceError::BodyTimeout { timeout_s: 10.0 }, 408),
            (ServiceError::Invalid(RequestError { field: "f".into(), message: "m".into() }), 422),
            (ServiceError::PayloadTooLarge { limit_bytes: 1 }, 413),
            (ServiceError::Unauthorized("no token".into()), 401),
            (ServiceError::NotFound, 404),
            (ServiceError::MethodNotAllowed, 405),
            (ServiceError::Overloaded { capacity: 1, retry_after_s: 1 }, 503),
            (ServiceError::NotReady("draining".into()), 503),
            (ServiceError::SimulationBudget("b".into()), 504),
            (ServiceError::RequestTimeout, 504),
            (ServiceError::Internal("secret".into()), 500),
        ];
        for (e, s) in cases {
            assert_eq!(e.status().as_u16(), s);
            assert_eq!(e.problem().status, s);
        }
    }

    #[test]
    fn internal_details_are_not_sent() {
        let p = ServiceError::Internal("secret path /etc".into()).problem();
        assert!(!p.detail.contains("secret"));
    }

    #[test]
    fn invalid_names_the_field() {
        let p = ServiceError::Invalid(RequestError { field: "adhesion.constant".into(), message: "bound".into() })
            .problem();
        assert_eq!(p.field.as_deref(), Some("adhesion.constant"));
        assert!(p.detail.contains("adhesion.constant"));
    }
}
