//! ptc-brake: closed-loop braking-distance prediction for freight trains.
//!
//! * [`engine`]: the physics, control and numerics (plain Rust: no async, no I/O).
//! * [`api`]: the request contract and its parsing into validated [`engine::Scenario`]s.
//! * [`service`]: the HTTP service over both.
//! * [`study`]: the dissertation's studies and the project's own (`ptc-brake study`): cases,
//!   checks, tables and figures, on top of [`api`] and [`engine`].
#![forbid(unsafe_code)]
#![warn(missing_docs)]

pub mod api;
pub mod engine;
pub mod service;
pub mod study;
