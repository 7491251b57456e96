//! Studies that reproduce the dissertation's chapters: run cases, tabulate, plot.

pub mod airbrake;
pub mod calibrate;
pub mod cases;
pub mod checks;
pub mod compare;
pub mod couplers;
pub mod error;
pub mod figures;
pub mod plot;
pub mod ptc;
pub mod report;
pub mod runner;
pub mod slide;

pub use error::StudyError;
pub mod seed;

/// Vehicles in a study's request (the sum of its consist entries' counts), for the studies'
/// tests that every arrangement they compare carries the same train.
#[cfg(test)]
fn vehicles_in(request: &serde_json::Value) -> u64 {
    let entries = request["consist"].as_array().into_iter().flatten();
    entries.map(|e| e["count"].as_u64().unwrap_or(0)).sum()
}
