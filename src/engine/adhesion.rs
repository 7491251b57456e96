//! Adhesion coefficient μ at the wheel–rail contact (physics.md §3): an input, constant or a
//! table against time, distance or speed, or the Curtius–Kniffler curve.

pub use super::table::{Interpolation, Table};

/// The adhesion model of one prediction.
#[derive(Clone, Debug, PartialEq)]
pub enum Adhesion {
    /// The same μ everywhere and always.
    Constant(f64),
    /// μ against time since braking was requested (s).
    ByTime(Table),
    /// μ against position along the track (m), felt by each wheelset under its own position.
    ByDistance(Table),
    /// μ against the wheelset's forward speed (km/h).
    BySpeed(Table),
    /// Curtius–Kniffler `μ(v) = 7.5/(v + 44) + 0.161` (v in km/h), times a rail-condition factor.
    CurtiusKniffler {
        /// Rail-condition factor (-): 1 for dry rail, lower for wet or contaminated rail.
        factor: f64,
    },
}

/// What μ depends on, evaluated for one wheelset.
#[derive(Clone, Copy, Debug)]
pub struct AdhesionAt {
    /// μ (-).
    pub mu: f64,
    /// ∂μ/∂position (1/m).
    pub d_position: f64,
    /// ∂μ/∂speed (s/m).
    pub d_speed: f64,
}

impl Adhesion {
    /// μ for a wheelset at track position `position_m` moving at `speed_mps`, at time `t_s`.
    pub fn at(&self, t_s: f64, position_m: f64, speed_mps: f64) -> AdhesionAt {
        let none = |mu| AdhesionAt { mu, d_position: 0.0, d_speed: 0.0 };
        match self {
            Adhesion::Constant(mu) => none(*mu),
            Adhesion::ByTime(t) => none(t.eval(t_s).0),
            Adhesion::ByDistance(t) => {
                let (mu, s) = t.eval(position_m);
                AdhesionAt { mu, d_position: s, d_speed: 0.0 }
            }
            Adhesion::BySpeed(t) => {
                let (mu, s) = t.eval(speed_mps * 3.6);
                AdhesionAt { mu, d_position: 0.0, d_speed: s * 3.6 }
            }
            Adhesion::CurtiusKniffler { factor } => {
                let v = (speed_mps * 3.6).max(0.0);
                let mu = factor * (7.5 / (v + 44.0) + 0.161);
                let d = if speed_mps > 0.0 { -factor * 7.5 / (v + 44.0).powi(2) * 3.6 } else { 0.0 };
                AdhesionAt { mu: mu.min(1.0), d_position: 0.0, d_speed: d }
            }
        }
    }

    /// Times at which μ jumps or kinks (for the integrator to land on).
    pub fn time_breakpoints(&self) -> Vec<f64> {
        match self {
            Adhesion::ByTime(t) => t.breakpoints().collect(),
            _ => Vec::new(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn curtius_kniffler_at_rest_and_speed() {
        let a = Adhesion::CurtiusKniffler { factor: 1.0 };
        assert!((a.at(0.0, 0.0, 0.0).mu - (7.5 / 44.0 + 0.161)).abs() < 1e-12);
        assert!(a.at(0.0, 0.0, 25.0).mu < a.at(0.0, 0.0, 10.0).mu);
    }
}
