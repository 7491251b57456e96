//! Wheel–rail contact (ch. 2.2, 4.2.2): Hertz ellipse, Kalker's empirical creep force, and the
//! friction coefficient's fall with slip velocity (Polach).

pub mod friction;
pub mod hertz;
pub mod kalker;

pub use friction::{FallingFriction, FrictionLaw};
pub use hertz::{ContactGeometry, Ellipse};
pub use kalker::{creep_force, creep_force_with, creep_slope, normalized_creep, CreepForce, CreepSlope};
