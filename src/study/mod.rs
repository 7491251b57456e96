//! Studies that reproduce the dissertation's chapters: run cases, tabulate, plot.

pub mod seed;
