//! The request contract (api.md "PredictRequest") and its parsing into a validated
//! [`crate::engine::Scenario`]. Units are converted here, once.

pub mod request;

pub use request::{PredictRequest, RequestError};
