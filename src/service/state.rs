//! Shared application state and the one path every prediction takes: quantize (optional),
//! validate with the configured limits, look up or run through the cache, simulate on the pool.

use super::cache::{canonical_key, quantize, PredictionCache, SimulatedInputs};
use super::configuration::Settings;
use super::error::ServiceError;
use super::pool::Pool;
use super::telemetry::names;
use crate::api::request::Limits;
use crate::api::PredictRequest;
use crate::engine::Prediction;
use serde::{Deserialize, Serialize};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use tokio::sync::Semaphore;
use utoipa::ToSchema;

/// A Prediction as the service answers it: the engine's Prediction, plus the inputs actually
/// simulated when conservative quantization is on.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, ToSchema)]
pub struct PredictionResponse {
    /// The prediction.
    #[serde(flatten)]
    pub prediction: Prediction,
    /// Present when quantization is on: the speed and adhesion actually simulated.
    #[serde(skip_serializing_if = "Option::is_none", default)]
    pub simulated_inputs: Option<SimulatedInputs>,
}

/// How a simulation gets its place in the pool.
#[derive(Clone)]
pub enum Placement {
    /// Take a place now or answer 503.
    Admit,
    /// Wait for one of a batch's already admitted places.
    Reserved(Arc<Semaphore>),
}

/// Everything the handlers share.
pub struct AppState {
    /// The loaded settings.
    pub settings: Settings,
    /// Request limits derived from the settings.
    pub limits: Limits,
    /// Simulation pool.
    pub pool: Pool,
    /// Prediction cache.
    pub cache: PredictionCache,
    /// Set once shutdown has begun.
    pub draining: AtomicBool,
    /// The generated OpenAPI document.
    pub openapi_json: serde_json::Value,
}

/// Cheaply clonable handle to the state.
pub type SharedState = Arc<AppState>;

impl AppState {
    /// Whether the service should receive traffic.
    pub fn ready(&self) -> bool {
        !self.draining.load(Ordering::SeqCst) && !self.pool.saturated()
    }

    /// Runs one request to a prediction.
    pub async fn predict(
        &self,
        mut req: PredictRequest,
        placement: Placement,
    ) -> Result<PredictionResponse, ServiceError> {
        let q = &self.settings.cache.quantize;
        let simulated_inputs = q.enabled.then(|| quantize(&mut req, q));
        let scenario = req.into_scenario_with(&self.limits)?;
        let key = canonical_key(&scenario);
        let (prediction, status) = self
            .cache
            .get_or_compute(key, || async move {
                match placement {
                    Placement::Admit => {
                        let admission = self.pool.try_admit().inspect_err(|_| {
                            metrics::counter!(names::SHED).increment(1);
                        })?;
                        self.pool.simulate(scenario, admission).await
                    }
                    Placement::Reserved(places) => {
                        let place = places
                            .acquire_owned()
                            .await
                            .map_err(|_| ServiceError::Internal("batch places closed".to_string()))?;
                        self.pool.simulate(scenario, place).await
                    }
                }
            })
            .await?;
        let mut prediction = Prediction::clone(&prediction);
        prediction.cache = status.map(|s| s.as_str().to_string());
        Ok(PredictionResponse { prediction, simulated_inputs })
    }
}
