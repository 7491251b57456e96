//! Extractors whose rejections are [`ServiceError`]s, so malformed input also answers
//! `application/problem+json`, naming the field it failed at.

use super::error::ServiceError;
use super::state::SharedState;
use crate::api::decode;
use axum::body::Bytes;
use axum::extract::{FromRequest, FromRequestParts, Request};
use axum::http::header::CONTENT_TYPE;
use axum::http::request::Parts;
use axum::http::{HeaderMap, StatusCode};
use serde::de::DeserializeOwned;

/// A JSON body: 415 unless declared as JSON, 408 when it does not arrive within
/// `server.body_timeout_s`, 413 when too large, 400 when malformed, mistyped or with unknown
/// fields.
pub struct Json<T>(pub T);

/// Whether the request declares a JSON body: `application/json` or any `application/*+json`,
/// with or without parameters such as `charset=utf-8`.
pub fn declares_json(headers: &HeaderMap) -> bool {
    let Some(v) = headers.get(CONTENT_TYPE).and_then(|v| v.to_str().ok()) else { return false };
    let essence = v.split(';').next().unwrap_or_default().trim().to_ascii_lowercase();
    essence == "application/json" || (essence.starts_with("application/") && essence.ends_with("+json"))
}

impl<T: DeserializeOwned> FromRequest<SharedState> for Json<T> {
    type Rejection = ServiceError;

    async fn from_request(req: Request, state: &SharedState) -> Result<Self, Self::Rejection> {
        if !declares_json(req.headers()) {
            let got = req.headers().get(CONTENT_TYPE).and_then(|v| v.to_str().ok()).map(str::to_string);
            return Err(ServiceError::UnsupportedMediaType { got });
        }
        let read = Bytes::from_request(req, state);
        let bytes = tokio::time::timeout(state.settings.body_timeout(), read)
            .await
            .map_err(|_| ServiceError::BodyTimeout { timeout_s: state.settings.server.body_timeout_s })?
            .map_err(|e| {
                if e.status() == StatusCode::PAYLOAD_TOO_LARGE {
                    ServiceError::PayloadTooLarge { limit_bytes: state.settings.limits.max_body_bytes }
                } else {
                    ServiceError::BadRequest(decode::DecodeError { field: String::new(), message: e.body_text() })
                }
            })?;
        decode::json(&bytes).map(Json).map_err(ServiceError::BadRequest)
    }
}

/// A query string: 400 naming the parameter when one is missing, mistyped or unknown.
pub struct Query<T>(pub T);

impl<S: Send + Sync, T: DeserializeOwned> FromRequestParts<S> for Query<T> {
    type Rejection = ServiceError;

    async fn from_request_parts(parts: &mut Parts, _state: &S) -> Result<Self, Self::Rejection> {
        decode::query(parts.uri.query().unwrap_or_default()).map(Query).map_err(ServiceError::BadRequest)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use axum::http::HeaderValue;

    #[test]
    fn json_media_types() {
        let with = |v: &'static str| {
            let mut h = HeaderMap::new();
            h.insert(CONTENT_TYPE, HeaderValue::from_static(v));
            declares_json(&h)
        };
        assert!(with("application/json"));
        assert!(with("Application/JSON; charset=utf-8"));
        assert!(with("application/merge-patch+json"));
        assert!(!with("text/plain"));
        assert!(!with("application/x-www-form-urlencoded"));
        assert!(!declares_json(&HeaderMap::new()));
    }
}
