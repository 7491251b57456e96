//! Shared application state and the one path every prediction takes: quantize (optional),
//! validate with the configured limits, look up or run through the cache, simulate on the pool.

use super::cache::{quantize, record_source, CacheKey, CacheSource, CacheStatus, PredictionCache, SimulatedInputs};
use super::configuration::Settings;
use super::error::ServiceError;
use super::held::HeldResponses;
use super::pool::Pool;
use super::telemetry::names;
use crate::api::request::Limits;
use crate::api::PredictRequest;
use crate::engine::{Prediction, Scenario};
use serde::{Deserialize, Serialize};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use tokio::sync::Semaphore;
use utoipa::ToSchema;

/// A Prediction as the service answers it: the engine's Prediction, whether it came from the
/// cache, and the inputs actually simulated when conservative quantization is on.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, ToSchema)]
pub struct PredictionResponse {
    /// The prediction.
    #[serde(flatten)]
    pub prediction: Prediction,
    /// `hit` or `miss`; absent when the cache is off (`cache.enabled = false`).
    #[serde(skip_serializing_if = "Option::is_none", default)]
    pub cache: Option<CacheStatus>,
    /// Present when quantization is on: the speed and adhesion actually simulated.
    #[serde(skip_serializing_if = "Option::is_none", default)]
    pub simulated_inputs: Option<SimulatedInputs>,
}

/// How a simulation gets its place in the pool.
#[derive(Clone)]
pub enum Placement {
    /// Take a place now or answer 503.
    Admit,
    /// Wait for one of a batch's already admitted single-lane places (a sampled item takes a
    /// place in the sampled lane instead, as if alone).
    Reserved {
        /// The batch's places.
        places: Arc<Semaphore>,
    },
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
    /// Answers waiting for their readers, against `server.max_held_response_bytes`.
    pub held: Arc<HeldResponses>,
}

/// Cheaply clonable handle to the state.
pub type SharedState = Arc<AppState>;

impl AppState {
    /// Whether the service should receive traffic.
    /// A busy pool is not a reason to take the replica out: a full lane answers 503 at once
    /// (which a load balancer retries elsewhere) and frees within a budget, while a replica
    /// taken out of rotation for a moment of load sends its share to the others, which are
    /// just as busy.
    pub fn ready(&self) -> bool {
        !self.draining.load(Ordering::SeqCst)
    }

    /// Runs one request to a prediction.
    pub async fn predict(&self, req: PredictRequest, placement: Placement) -> Result<PredictionResponse, ServiceError> {
        let prepared = self.prepare(req)?;
        self.run(prepared, placement).await
    }

    /// Quantizes (when configured) and validates a request, and computes its cache key: the
    /// part of [`AppState::predict`] that needs neither the cache nor the pool.
    pub fn prepare(&self, mut req: PredictRequest) -> Result<Prepared, ServiceError> {
        let q = &self.settings.cache.quantize;
        let simulated_inputs = q.enabled.then(|| quantize(&mut req, q));
        let scenario = req.into_scenario_with(&self.limits)?;
        let key = CacheKey::of(&scenario);
        Ok(Prepared { scenario, key, simulated_inputs })
    }

    /// The answer to a prepared request if the cache (local or shared) already holds it (a
    /// hit, counted), without taking a pool place or waiting for a simulation in flight.
    pub async fn cached(&self, prepared: &Prepared) -> Option<PredictionResponse> {
        let (prediction, source) = self.cache.get(&prepared.key).await?;
        Some(respond(&prediction, Some(source), prepared.simulated_inputs.clone()))
    }

    /// Answers a prepared request from the cache, from an identical simulation in flight, or by
    /// simulating it with a place taken as `placement` says.
    pub async fn run(&self, prepared: Prepared, placement: Placement) -> Result<PredictionResponse, ServiceError> {
        let work = prepared.work();
        let Prepared { scenario, key, simulated_inputs } = prepared;
        let (prediction, source) = self
            .cache
            .get_or_compute(key, || async move {
                match placement {
                    Placement::Admit => {
                        let admission = self.pool.try_admit_work(work).inspect_err(|_| {
                            metrics::counter!(names::SHED).increment(1);
                        })?;
                        self.pool.simulate(scenario, admission).await
                    }
                    // A sampled item runs in the sampled lane, which the batch did not reserve:
                    // it takes a place there now, as if alone.
                    Placement::Reserved { .. } if work > 1 => {
                        let admission = self.pool.try_admit_work(work).inspect_err(|_| {
                            metrics::counter!(names::SHED).increment(1);
                        })?;
                        self.pool.simulate(scenario, admission).await
                    }
                    Placement::Reserved { places, .. } => {
                        // A batch reserves one place per distinct single item; an item takes one.
                        let place = places
                            .acquire_owned()
                            .await
                            .map_err(|_| ServiceError::Internal("batch places closed".to_string()))?;
                        self.pool.simulate(scenario, place).await
                    }
                }
            })
            .await?;
        Ok(respond(&prediction, source, simulated_inputs))
    }
}

/// A validated request with its cache key, ready to be looked up or simulated.
pub struct Prepared {
    scenario: Scenario,
    key: CacheKey,
    simulated_inputs: Option<SimulatedInputs>,
}

impl Prepared {
    /// The cache key (the digest of the canonical question).
    pub fn key(&self) -> &str {
        self.key.digest()
    }

    /// Simulations this request runs: one, or with `uncertainty` the nominal run and its
    /// samples. More than one puts the request in the pool's sampled lane.
    pub fn work(&self) -> usize {
        self.scenario.uncertainty.as_ref().map_or(1, |u| u.samples + 1)
    }
}

fn respond(
    prediction: &Prediction,
    source: Option<CacheSource>,
    simulated_inputs: Option<SimulatedInputs>,
) -> PredictionResponse {
    if let Some(source) = source {
        record_source(source);
    }
    PredictionResponse { prediction: prediction.clone(), cache: source.map(|s| s.status()), simulated_inputs }
}
