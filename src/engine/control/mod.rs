//! Dynamic-brake control: fixed notches (chapter 4) and the Model Reference Adaptive
//! Controller of chapters 2.4 and 5.3 ([`mrac`]), and a PID baseline ([`pid`]).

pub mod calibration;
pub mod estimator;
pub mod mrac;
pub mod pid;

pub use estimator::{Measurement, MeasurementKind, SlopeEstimator};
pub use mrac::{Arrangement, DesiredOutput, MracParams};
pub use pid::PidParams;
