//! Optional bearer-token authentication of the simulation routes.
//!
//! Off while `auth.tokens` is empty (the default). With tokens configured, `POST /predict`,
//! `GET /predict`, `POST /predict/batch`, `POST /enforcement` and `POST /spacing` need `Authorization: Bearer
//! <token>` naming one of them; anything else answers 401 problem+json with
//! `WWW-Authenticate: Bearer`. Health, readiness, metrics, the OpenAPI document and the docs
//! stay open. Tokens are compared in constant time.

use super::configuration::Secret;
use super::error::ServiceError;
use super::state::SharedState;
use axum::extract::{Request, State};
use axum::http::header::AUTHORIZATION;
use axum::middleware::Next;
use axum::response::{IntoResponse, Response};

/// Equality of two byte strings in time that depends only on their lengths, not on where they
/// differ.
pub fn constant_time_eq(a: &[u8], b: &[u8]) -> bool {
    let n = a.len().max(b.len());
    let mut diff = a.len() ^ b.len();
    for i in 0..n {
        let x = a.get(i).copied().unwrap_or(0);
        let y = b.get(i).copied().unwrap_or(0);
        diff |= usize::from(x ^ y);
    }
    std::hint::black_box(diff) == 0
}

/// Whether `presented` is one of `tokens`; every token is compared, whatever the outcome.
pub fn token_matches(tokens: &[Secret], presented: &[u8]) -> bool {
    tokens.iter().fold(false, |found, t| constant_time_eq(t.expose(), presented) | found)
}

/// The token of an `Authorization: Bearer <token>` header (scheme case-insensitive).
fn bearer(req: &Request) -> Option<&[u8]> {
    let v = req.headers().get(AUTHORIZATION)?.as_bytes();
    let (scheme, rest) = (v.get(..7)?, v.get(7..)?);
    if !scheme.eq_ignore_ascii_case(b"bearer ") {
        return None;
    }
    let start = rest.iter().position(|b| *b != b' ')?;
    Some(&rest[start..])
}

/// Middleware on the protected routes: passes the request on when auth is off or the token is
/// known, answers 401 otherwise.
pub async fn require_bearer(State(state): State<SharedState>, req: Request, next: Next) -> Response {
    let tokens = &state.settings.auth.tokens;
    if tokens.is_empty() {
        return next.run(req).await;
    }
    match bearer(&req) {
        Some(t) if token_matches(tokens, t) => next.run(req).await,
        Some(_) => ServiceError::Unauthorized("the bearer token is not valid".into()).into_response(),
        None => {
            ServiceError::Unauthorized("an Authorization: Bearer <token> header is required".into()).into_response()
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn equality() {
        assert!(constant_time_eq(b"abc", b"abc"));
        assert!(!constant_time_eq(b"abc", b"abd"));
        assert!(!constant_time_eq(b"abc", b"ab"));
        assert!(!constant_time_eq(b"", b"a"));
        assert!(constant_time_eq(b"", b""));
        // A longer string whose prefix is the token is not the token.
        assert!(!constant_time_eq(b"abc", b"abc\0"));
    }

    #[test]
    fn any_configured_token_matches() {
        let tokens = vec![Secret::new("first-token-0123456789"), Secret::new("second-token-0123456789")];
        assert!(token_matches(&tokens, b"second-token-0123456789"));
        assert!(!token_matches(&tokens, b"third-token-0123456789"));
        assert!(!token_matches(&[], b"anything"));
    }
}
