//! Extractors whose rejections are [`ServiceError`]s, so malformed input also answers
//! `application/problem+json`.

use super::error::ServiceError;
use super::state::SharedState;
use axum::body::Bytes;
use axum::extract::{FromRequest, FromRequestParts, Request};
use axum::http::request::Parts;
use axum::http::StatusCode;
use serde::de::DeserializeOwned;

/// A JSON body: 400 when malformed, mistyped or with unknown fields; 413 when too large.
pub struct Json<T>(pub T);

impl<T: DeserializeOwned> FromRequest<SharedState> for Json<T> {
    type Rejection = ServiceError;

    async fn from_request(req: Request, state: &SharedState) -> Result<Self, Self::Rejection> {
        let bytes = Bytes::from_request(req, state).await.map_err(|e| {
            if e.status() == StatusCode::PAYLOAD_TOO_LARGE {
                ServiceError::PayloadTooLarge { limit_bytes: state.settings.limits.max_body_bytes }
            } else {
                ServiceError::BadRequest(e.body_text())
            }
        })?;
        serde_json::from_slice(&bytes).map(Json).map_err(|e| ServiceError::BadRequest(format!("JSON body: {e}")))
    }
}

/// A query string: 400 when a parameter is missing, mistyped or unknown.
pub struct Query<T>(pub T);

impl<S: Send + Sync, T: DeserializeOwned> FromRequestParts<S> for Query<T> {
    type Rejection = ServiceError;

    async fn from_request_parts(parts: &mut Parts, _state: &S) -> Result<Self, Self::Rejection> {
        axum::extract::Query::<T>::try_from_uri(&parts.uri)
            .map(|q| Query(q.0))
            .map_err(|e| ServiceError::BadRequest(e.body_text()))
    }
}
