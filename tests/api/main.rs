//! Integration tests of the HTTP service over real TCP: each test spawns its own app on port 0.
#![forbid(unsafe_code)]

mod auth;
mod batch;
mod cache;
mod cancellation;
mod connections;
mod determinism;
mod edges;
mod errors;
mod held;
mod helpers;
mod library;
mod lifecycle;
mod openapi;
mod operations;
mod predict;
mod ptc;
mod shared_cache;
mod shedding;
mod spacing;
