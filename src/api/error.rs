//! The validation error, and the short number format its messages use ([`num`], the engine's).

pub use crate::engine::text::num;

/// A request that makes no physical sense: which field, and what bound it broke.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{field}: {message}")]
pub struct RequestError {
    /// Dotted path of the offending field, e.g. `consist[1].vehicle.carbody_mass_kg`.
    pub field: String,
    /// What is wrong and the bound.
    pub message: String,
}

impl RequestError {
    /// The same error for a request nested under `prefix` (`train`, `follower`): its field
    /// path gains the prefix.
    pub fn within(self, prefix: &str) -> RequestError {
        RequestError { field: format!("{prefix}.{}", self.field), message: self.message }
    }
}

/// A [`RequestError`] for `field`.
pub fn err(field: impl Into<String>, message: impl Into<String>) -> RequestError {
    RequestError { field: field.into(), message: message.into() }
}
