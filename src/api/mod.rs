//! The request contract (api.md "PredictRequest"): decoding text into request types
//! ([`decode`]), the bounds of every number ([`bounds`]), and validation into an engine
//! [`crate::engine::Scenario`] ([`request`]). Units are converted here, once.

pub mod bounds;
pub mod decode;
pub mod error;
pub mod request;

pub use decode::DecodeError;
pub use error::RequestError;
pub use request::{Limits, PredictRequest};
