//! The physics and control engine: plain Rust, no async, no I/O, no global state.
//!
//! | dissertation | module |
//! |---|---|
//! | ch. 3, eq 3.1–3.14: carbody, bogie, wheelset equations | [`model::full`] (one file a job) |
//! | one degree of freedom per vehicle, for long consists | [`model::reduced`] |
//! | what both models read alike: adhesion, track, couplers, resistance | [`model::environment`] |
//! | Tables 2.1, 2.3, μ tables, gradient profile: one table type with its slope | [`table`] |
//! | Table 4.1 parameters | [`vehicle`] |
//! | eq 2.2–2.7, Table 2.1: Hertz ellipse | [`contact::hertz`] |
//! | eq 2.10–2.13, Table 2.3: Kalker creep, lock-up | [`contact::kalker`] |
//! | eq 2.21, 4.2–4.5: Davis resistance | [`resistance`] |
//! | eq 2.22: curve resistance, grade | [`track`] |
//! | eq 3.7, 3.8: couplers | [`coupler`] |
//! | the train as one body, every vehicle's forces, couplers quasi-static | [`model::rigid`] |
//! | physics.md §3: μ constant, in tables against time, distance or speed, Curtius–Kniffler | [`adhesion`] |
//! | ch. 2.3.2, 4.2.3, 5.3.1: DC and AC dynamic brakes | [`brakes::dynamic`] |
//! | ch. 2.3.3, 4.2.4: air brake | [`brakes::air`] |
//! | airbrake.md: automatic air brake, propagation, cylinders, shoes, ECP | [`brakes::pneumatic`] |
//! | ch. 2.4, 5.3: notches, MRAC, the PID baseline, the N/S_T calibration, the estimator | [`control`] |
//! | the validated input: consist, track, adhesion, braking, options | [`scenario`] |
//! | integration | [`solver`] |
//! | stopping distance, envelope, lock-up: observer and recorder of a run | [`predict`] |
//! | the result of a run | [`prediction`] |
//! | ptc.md: confidence, enforcement and braking curve, spacing, verdicts | [`ptc`] |
//! | km/h at the edges, numbers in words | [`units`], [`text`] |

pub mod adhesion;
pub mod brakes;
pub mod contact;
pub mod control;
pub mod coupler;
pub mod disturbance;
pub mod model;
pub mod predict;
pub mod prediction;
pub mod ptc;
pub mod resistance;
pub mod scenario;
pub mod smooth;
pub mod solver;
pub mod table;
pub mod text;
pub mod track;
pub mod units;
pub mod vehicle;

pub use predict::{predict, Budget, EngineError};
pub use prediction::Prediction;
pub use scenario::Scenario;

/// Version of the model and numerics; part of every cache key and reported in predictions.
/// The suffix steps whenever what a default request predicts moves; CHANGELOG.md says what
/// moved in each step and by how much.
pub const MODEL_VERSION: &str = concat!("ptc-brake-", env!("CARGO_PKG_VERSION"), "-m9");
