//! The HTTP service: a thin layer over [`crate::engine`] and [`crate::api`].
//!
//! * [`startup`]: router, binding, graceful shutdown.
//! * [`listener`]: the accept loop and its connection bounds.
//! * [`configuration`]: embedded defaults, file, environment.
//! * [`telemetry`]: logs, request ids, metrics.
//! * [`error`]: the one error type and its problem+json rendering.
//! * [`routes`]: one module per resource.
//! * [`pool`]: the simulation thread pool and its admission control.
//! * [`cache`]: canonical keys, single flight, quantization.
//! * [`state`]: shared state and the one path every prediction takes.
//! * [`batch`]: a list of predictions sharing the places the batch gets.
//! * [`held`]: answers built and not yet read, bounded.
//! * [`extract`]: JSON and query extractors that answer problem+json.
//! * [`auth`]: optional bearer-token authentication of the simulation routes (`/predict`, `/predict/batch`, `/enforcement`, `/spacing`).

pub mod auth;
pub mod batch;
pub mod cache;
pub mod configuration;
pub mod error;
pub mod extract;
pub mod held;
pub mod listener;
pub mod pool;
pub mod routes;
pub mod startup;
pub mod state;
pub mod telemetry;

pub use configuration::Settings;
pub use startup::{Application, ShutdownHandle};
