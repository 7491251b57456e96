//! What the answer includes beyond the Prediction's fields: a trace. Output options never
//! change a result (tests/physics.rs checks it).

use super::Limits;
use crate::api::bounds;
use crate::api::error::{err, num, RequestError};
use crate::engine::scenario::OutputOptions;
use serde::{Deserialize, Serialize};
use utoipa::ToSchema;

/// Default trace sample interval (s).
pub const DEFAULT_TRACE_INTERVAL_S: f64 = 0.5;

/// Output options.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct OutputSpec {
    /// Include a trace (default false; true when `trace_interval_s` is given).
    pub trace: Option<bool>,
    /// Trace sample interval (s). Default 0.5.
    pub trace_interval_s: Option<f64>,
}

impl OutputSpec {
    /// The engine's output options, for a run of at most `max_time_s` of a train of `vehicles`.
    ///
    /// The trace's size is bounded before the run, by the most samples it can hold: one per
    /// interval up to the time cap `max_time_s` (a run ends there at the latest; a shorter
    /// estimate from speed and deceleration does not hold on a descent the brakes cannot
    /// hold), times the vehicles (each sample carries a coupler force and a cylinder pressure
    /// per vehicle), against `limits.max_trace_cells`.
    pub fn into_output(self, max_time_s: f64, vehicles: usize, limits: &Limits) -> Result<OutputOptions, RequestError> {
        let interval = bounds::TRACE_INTERVAL_S
            .check("output.trace_interval_s", self.trace_interval_s.unwrap_or(DEFAULT_TRACE_INTERVAL_S))?;
        let trace = self.trace.unwrap_or(false) || self.trace_interval_s.is_some();
        if trace && max_time_s / interval > limits.max_trace_points as f64 {
            return Err(err(
                "output.trace_interval_s",
                format!(
                    "at most {} trace points: with max_time_s {} the interval must be at least {} s",
                    limits.max_trace_points,
                    num(max_time_s),
                    num(max_time_s / limits.max_trace_points as f64)
                ),
            ));
        }
        let vehicles = vehicles.max(1) as f64;
        let cells = (max_time_s / interval).floor() * vehicles;
        if trace && cells > limits.max_trace_cells as f64 {
            // The smallest interval that fits, rounded up to the millisecond so it does fit.
            let least_s = (max_time_s * vehicles / limits.max_trace_cells as f64 * 1e3).ceil() / 1e3;
            return Err(err(
                "output.trace_interval_s",
                format!(
                    "at most {} trace samples times vehicles: {} vehicles up to model.max_time_s {} s need an \
                     interval of at least {} s (or a lower model.max_time_s), got {} s",
                    limits.max_trace_cells,
                    num(vehicles),
                    num(max_time_s),
                    num(least_s),
                    num(interval)
                ),
            ));
        }
        Ok(OutputOptions { trace_interval_s: trace.then_some(interval), distance_only: false })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn traced(interval_s: f64) -> OutputSpec {
        OutputSpec { trace: Some(true), trace_interval_s: Some(interval_s) }
    }

    #[test]
    fn the_trace_of_a_long_train_is_bounded_before_it_is_built() {
        let limits = Limits::default();
        // The measured 150 MB answer: 400 vehicles, 0.05 s, the default 1,800 s cap.
        let e = traced(0.05).into_output(1800.0, 400, &limits).unwrap_err();
        assert_eq!(e.field, "output.trace_interval_s");
        assert!(e.message.contains("at least 0.36 s"), "{}", e.message);
        // The interval it names fits, and so do the default interval and a short train.
        assert!(traced(0.36).into_output(1800.0, 400, &limits).is_ok());
        assert!(traced(0.5).into_output(1800.0, 400, &limits).is_ok());
        assert!(traced(0.05).into_output(1800.0, 4, &limits).is_ok());
        // A lower time cap makes room for a finer trace.
        assert!(traced(0.05).into_output(200.0, 400, &limits).is_ok());
        // No trace, no bound.
        assert!(OutputSpec::default().into_output(1800.0, 400, &limits).is_ok());
    }
}
