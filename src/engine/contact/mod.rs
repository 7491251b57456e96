//! Wheel–rail contact (ch. 2.2, 4.2.2): Hertz ellipse and Kalker's empirical creep force.

pub mod hertz;
pub mod kalker;

pub use hertz::{ContactGeometry, Ellipse};
pub use kalker::{creep_force, creep_slope, normalized_creep, CreepForce, CreepSlope};

/// Linear interpolation in a table sorted by its first column; clamps at the ends.
pub(crate) fn interp(table: &[(f64, f64)], x: f64) -> f64 {
    let first = table[0];
    let last = table[table.len() - 1];
    if x <= first.0 {
        return first.1;
    }
    if x >= last.0 {
        return last.1;
    }
    let i = table.partition_point(|p| p.0 <= x);
    let (x0, y0) = table[i - 1];
    let (x1, y1) = table[i];
    y0 + (y1 - y0) * (x - x0) / (x1 - x0)
}
