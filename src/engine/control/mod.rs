//! Dynamic-brake control: fixed notches (chapter 4) and the Model Reference Adaptive
//! Controller of chapters 2.4 and 5.3 ([`mrac`]).

pub mod mrac;

pub use mrac::{Arrangement, DesiredOutput, MracParams};
