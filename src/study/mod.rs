//! Studies that reproduce the dissertation's chapters: run cases, tabulate, plot.

pub mod calibrate;
pub mod cases;
pub mod compare;
pub mod plot;
pub mod seed;
