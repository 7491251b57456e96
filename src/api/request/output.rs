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
    /// The engine's output options, for a run of at most `max_time_s`.
    pub fn into_output(self, max_time_s: f64, limits: &Limits) -> Result<OutputOptions, RequestError> {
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
        Ok(OutputOptions { trace_interval_s: trace.then_some(interval) })
    }
}
