//! Braking to a target (ptc.md "Targets and braking curves"): the braking distance to a target
//! speed at a confidence, the enforcement and warning distances, and the braking curve, whose
//! every point is solved for where braking starts, since on a track profile the braking
//! distance depends on it.

use super::distribution::{quantile, sorted};
use super::uncertainty::{sample_distances, Uncertainty};
use crate::engine::adhesion::Adhesion;
use crate::engine::predict::{predict, Budget, EngineError};
use crate::engine::scenario::Scenario;
use crate::engine::track::Curve;
use serde::{Deserialize, Serialize};
use utoipa::ToSchema;

/// The braking curve's start positions are solved to this tolerance (m).
pub const START_TOLERANCE_M: f64 = 0.01;
/// Most fixed-point iterations for one start position.
pub const MAX_START_ITERATIONS: usize = 30;

/// What an enforcement question asks.
#[derive(Clone, Debug, PartialEq)]
pub struct Question {
    /// Target position ahead of the train's front now (m).
    pub target_distance_m: f64,
    /// Speed to be at or below there (m/s); 0: stop there.
    pub target_speed_mps: f64,
    /// Time from the enforcement decision to the brake request, at the current speed (s).
    pub reaction_time_s: f64,
    /// Warning given this long before enforcement, at the current speed (s).
    pub warning_time_s: f64,
    /// Confidence of the braking distance (-); it reads the scenario's uncertainty, and without
    /// one the nominal answer is taken.
    pub confidence: f64,
    /// Speed step of the braking curve (m/s).
    pub curve_step_mps: f64,
}

/// The verdict.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, ToSchema)]
#[serde(rename_all = "snake_case")]
pub enum Status {
    /// Both distances positive.
    Clear,
    /// The warning distance is ≤ 0: warn the crew.
    Warning,
    /// The enforcement distance is ≤ 0 (or the train cannot meet the target): brake now.
    Enforce,
}

/// One point of the braking curve.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, ToSchema)]
pub struct CurvePoint {
    /// Speed when braking starts (km/h).
    pub speed_kmh: f64,
    /// Braking distance from there to the target speed (m), braking from `braking_start_m`;
    /// null when the train does not get down to the target speed.
    pub braking_distance_m: Option<f64>,
    /// Where braking from this speed must start (m ahead of the train's front now) to be at the
    /// target speed at the target; null as above.
    pub braking_start_m: Option<f64>,
    /// Fixed-point iterations the start position took (each one braking distance).
    pub iterations: usize,
}

/// The answer.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, ToSchema)]
pub struct Answer {
    /// Braking distance from a brake request now to the target speed, at the confidence (m);
    /// null when the train does not get down to it.
    pub braking_distance_m: Option<f64>,
    /// target distance − braking distance − v·reaction time (m); null as above.
    pub enforcement_distance_m: Option<f64>,
    /// enforcement distance − v·warning time (m); null as above.
    pub warning_distance_m: Option<f64>,
    /// The verdict.
    pub status: Status,
    /// Braking curve from the target speed up to the current speed.
    pub curve: Vec<CurvePoint>,
}

/// `s` begun `start_m` further along the track at `speed_mps`: every position-referenced input
/// (gradient, curves, μ against distance) shifted back by `start_m`.
pub fn shifted(s: &Scenario, start_m: f64, speed_mps: f64) -> Scenario {
    let mut p = s.clone();
    p.initial_speed_mps = speed_mps;
    p.track.gradient_permille = s.track.gradient_permille.iter().map(|&(x, g)| (x - start_m, g)).collect();
    p.track.curves = s
        .track
        .curves
        .iter()
        .map(|c| Curve { from_m: c.from_m - start_m, to_m: c.to_m - start_m, radius_m: c.radius_m })
        .collect();
    if let Adhesion::ByDistance(t) = &mut p.adhesion {
        for r in &mut t.rows {
            r.0 -= start_m;
        }
    }
    p
}

/// Braking distance of `s` to `target_speed_mps` (m): the nominal run's without uncertainty,
/// else the `confidence` quantile of the samples; `None` when it does not get there.
pub fn braking_distance(
    s: &Scenario,
    target_speed_mps: f64,
    confidence: f64,
    budget: &Budget,
) -> Result<Option<f64>, EngineError> {
    let mut to_target = s.clone();
    to_target.model.end_speed_mps = target_speed_mps;
    match to_target.uncertainty.take() {
        None => Ok(predict(&to_target, budget)?.stopping_distance_m),
        Some(u) => {
            let u = Uncertainty { confidence: vec![confidence], ..u };
            let samples = sample_distances(&to_target, &u, budget)?;
            Ok(quantile(&sorted(&samples.distances_m), confidence).stopping_distance_m)
        }
    }
}

/// Where braking from `speed_mps` must start so that start + braking distance = target
/// (fixed point x ← target − d(x), from x = target − d(0)), with the braking distance from
/// there and the iterations taken. The map contracts where the braking distance changes with
/// the start by less than the start does, which any braked train on a grade within the bounds
/// does; past [`MAX_START_ITERATIONS`] the last iterate is returned.
pub fn braking_start(
    s: &Scenario,
    q: &Question,
    speed_mps: f64,
    budget: &Budget,
) -> Result<(Option<f64>, Option<f64>, usize), EngineError> {
    if speed_mps <= q.target_speed_mps {
        return Ok((Some(0.0), Some(q.target_distance_m), 0));
    }
    let mut x = 0.0;
    let mut d = braking_distance(&shifted(s, x, speed_mps), q.target_speed_mps, q.confidence, budget)?;
    for i in 1..=MAX_START_ITERATIONS {
        let Some(dist) = d else { return Ok((None, None, i)) };
        let next = q.target_distance_m - dist;
        if (next - x).abs() < START_TOLERANCE_M && i > 1 {
            return Ok((Some(dist), Some(x), i));
        }
        x = next;
        d = braking_distance(&shifted(s, x, speed_mps), q.target_speed_mps, q.confidence, budget)?;
    }
    Ok((d, Some(x), MAX_START_ITERATIONS))
}

/// The speeds of the curve: the target speed, then up in steps, ending at the current speed.
pub fn curve_speeds_mps(target_mps: f64, current_mps: f64, step_mps: f64) -> Vec<f64> {
    let mut v = vec![target_mps];
    let mut k = 1.0;
    while target_mps + k * step_mps < current_mps - 1e-9 {
        v.push(target_mps + k * step_mps);
        k += 1.0;
    }
    if current_mps > target_mps {
        v.push(current_mps);
    }
    v
}

/// The enforcement answer for the train of `s` at its initial speed.
pub fn assess(s: &Scenario, q: &Question, budget: &Budget) -> Result<Answer, EngineError> {
    let v = s.initial_speed_mps;
    let braking_distance_m = braking_distance(s, q.target_speed_mps, q.confidence, budget)?;
    let enforcement_distance_m = braking_distance_m.map(|d| q.target_distance_m - d - v * q.reaction_time_s);
    let warning_distance_m = enforcement_distance_m.map(|e| e - v * q.warning_time_s);
    let status = match (enforcement_distance_m, warning_distance_m) {
        (Some(e), _) if e <= 0.0 => Status::Enforce,
        (None, _) => Status::Enforce,
        (_, Some(w)) if w <= 0.0 => Status::Warning,
        _ => Status::Clear,
    };
    let mut curve = Vec::new();
    for speed in curve_speeds_mps(q.target_speed_mps, v, q.curve_step_mps) {
        let (braking_distance_m, braking_start_m, iterations) = braking_start(s, q, speed, budget)?;
        curve.push(CurvePoint { speed_kmh: speed * 3.6, braking_distance_m, braking_start_m, iterations });
    }
    Ok(Answer { braking_distance_m, enforcement_distance_m, warning_distance_m, status, curve })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn curve_speeds_run_from_target_to_current() {
        let v = curve_speeds_mps(0.0, 50.0 / 3.6, 20.0 / 3.6);
        let kmh: Vec<f64> = v.iter().map(|x| (x * 3.6 * 1e6).round() / 1e6).collect();
        assert_eq!(kmh, vec![0.0, 20.0, 40.0, 50.0]);
        assert_eq!(curve_speeds_mps(5.0, 5.0, 1.0), vec![5.0]);
    }

    #[test]
    fn shifting_moves_every_position_input() {
        let mut s = Scenario::seed_notch(vec![crate::engine::vehicle::VehicleParams::wagon_loaded()], 30.0, 0.3, 1);
        s.track.gradient_permille = vec![(0.0, 0.0), (1000.0, -10.0)];
        let p = shifted(&s, 400.0, 5.0);
        assert_eq!(p.track.gradient_permille, vec![(-400.0, 0.0), (600.0, -10.0)]);
        assert_eq!(p.track.gradient_at(0.0), s.track.gradient_at(400.0));
        assert_eq!(p.initial_speed_mps, 5.0);
    }
}
