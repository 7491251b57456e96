//! The OpenAPI side of [`ServiceError`](super::ServiceError): the problem responses that the
//! simulation routes share, stated once. A route lists the groups it can answer with beside its
//! own 200, 400 and 422 (whose texts say what that route checks).

use super::Problem;
use utoipa::IntoResponses;

/// Problems of every simulation route: authentication and defects.
#[derive(IntoResponses)]
pub enum CommonProblems {
    /// Authentication is on (`auth.tokens`) and the request has no valid bearer token.
    #[response(status = 401, content_type = "application/problem+json",
        headers(("WWW-Authenticate" = String, description = "`Bearer`")))]
    Unauthorized(Problem),
    /// Internal error (details are logged).
    #[response(status = 500, content_type = "application/problem+json")]
    Internal(Problem),
}

/// Problems of a JSON body: its size, its arrival and its declared type.
#[derive(IntoResponses)]
pub enum BodyProblems {
    /// The body did not arrive within `server.body_timeout_s`.
    #[response(status = 408, content_type = "application/problem+json")]
    BodyTimeout(Problem),
    /// Body larger than the configured limit.
    #[response(status = 413, content_type = "application/problem+json")]
    PayloadTooLarge(Problem),
    /// The body is not declared as JSON (`content-type: application/json`).
    #[response(status = 415, content_type = "application/problem+json")]
    UnsupportedMediaType(Problem),
}

/// Problems of a route that simulates: a full pool and a spent budget.
#[derive(IntoResponses)]
pub enum PoolProblems {
    /// Simulation pool full, or answers already built wait for their readers beyond
    /// `server.max_held_response_bytes`.
    #[response(status = 503, content_type = "application/problem+json",
        headers(("Retry-After" = u64, description = "Seconds to wait before retrying")))]
    Overloaded(Problem),
    /// The simulations exceeded their wall-time budget.
    #[response(status = 504, content_type = "application/problem+json")]
    SimulationBudget(Problem),
}
