//! `PredictRequest`: what clients send, one file per part of the request. Every struct rejects
//! unknown fields, so a typo is an error rather than a silent default.
//! [`PredictRequest::into_scenario`] turns it into the engine's validated [`Scenario`], naming
//! the field and the bound on any violation; the bounds live in [`crate::api::bounds`].

mod adhesion;
mod braking;
mod consist;
mod model;
mod output;
mod track;
pub mod uncertainty;

pub use self::adhesion::{AdhesionSpec, CurtiusKnifflerSpec, InterpolationSpec};
pub use self::braking::{
    AirBrakeSpec, ApplicationSpec, ArrangementSpec, BrakingSpec, ControlSpec, LocomotiveAirSpec, MeasurementSpec,
    MotorSpec, MracSpec, PidSpec, PneumaticSpec, ShoeSpec, VehicleBrakeSpec,
};
pub use self::consist::{preset_motor, vehicles, ConsistEntry, Kind, Preset, VehicleSpec};
pub use self::model::{
    CouplerSpec, DisturbanceSpec, DisturbanceTargetSpec, Empty, FidelitySpec, ModelSpec, ResistanceSpec, SlackSpec,
    SolverSpec,
};
pub use self::output::OutputSpec;
pub use self::track::{CurveSpec, TrackSpec};
pub use self::uncertainty::UncertaintySpec;
pub use crate::api::error::RequestError;

use crate::api::bounds;
use crate::engine::scenario::Scenario;
use crate::engine::units::kmh_to_mps;
use serde::{Deserialize, Serialize};
use utoipa::ToSchema;

/// Upper bound on the initial speed (km/h).
pub const MAX_SPEED_KMH: f64 = bounds::INITIAL_SPEED_KMH.max;

/// Defines a request enum that mirrors an engine enum variant for variant (snake_case on the
/// wire), with its `From` conversion: the names are written once.
macro_rules! mirror_enum {
    ($(#[$doc:meta])* $spec:ident => $engine:ty { $( $(#[$vdoc:meta])* $variant:ident ),* $(,)? }) => {
        $(#[$doc])*
        #[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize, utoipa::ToSchema)]
        #[serde(rename_all = "snake_case")]
        pub enum $spec {
            $( $(#[$vdoc])* $variant, )*
        }

        impl From<$spec> for $engine {
            fn from(s: $spec) -> Self {
                match s {
                    $( $spec::$variant => <$engine>::$variant, )*
                }
            }
        }
    };
}
pub(crate) use mirror_enum;

/// A braking question: consist, speed, adhesion, and optionally brakes, track and model.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct PredictRequest {
    /// Vehicles front first.
    pub consist: Vec<ConsistEntry>,
    /// Speed at the brake request (km/h).
    pub initial_speed_kmh: f64,
    /// Adhesion estimate.
    pub adhesion: AdhesionSpec,
    /// Brakes.
    pub braking: Option<BrakingSpec>,
    /// Track profile.
    pub track: Option<TrackSpec>,
    /// Model options.
    pub model: Option<ModelSpec>,
    /// Output options.
    pub output: Option<OutputSpec>,
    /// Uncertain factors: sample them and report the distribution of the stopping distance
    /// (`distribution` in the Prediction). Absent: the deterministic answer alone.
    pub uncertainty: Option<UncertaintySpec>,
}

/// Limits a service or CLI imposes on requests.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Limits {
    /// Most vehicles in one consist.
    pub max_vehicles: usize,
    /// Most locomotives in one consist (each carries six axle controllers).
    pub max_locomotives: usize,
    /// Most trace samples.
    pub max_trace_points: usize,
    /// Most trace samples times vehicles.
    pub max_trace_cells: usize,
    /// Most rows in any table.
    pub max_table_rows: usize,
    /// Most samples of one `uncertainty`.
    pub max_uncertainty_samples: usize,
}

impl Default for Limits {
    fn default() -> Self {
        Self {
            max_vehicles: 400,
            max_locomotives: 24,
            max_trace_points: 100_000,
            max_trace_cells: 2_000_000,
            max_table_rows: 10_000,
            max_uncertainty_samples: 5_000,
        }
    }
}

impl PredictRequest {
    /// Parses JSON text into a request (malformed JSON, wrong types and unknown fields fail
    /// here, naming the field).
    pub fn from_json(text: &str) -> Result<Self, crate::api::DecodeError> {
        crate::api::decode::json(text.as_bytes())
    }

    /// Validates against the default limits.
    pub fn into_scenario(self) -> Result<Scenario, RequestError> {
        self.into_scenario_with(&Limits::default())
    }

    /// Validates and converts units: the only way into the engine.
    pub fn into_scenario_with(self, limits: &Limits) -> Result<Scenario, RequestError> {
        let mut braking = self.braking.unwrap_or_default();
        // A DC preset such as the SD40-2 brakes as DC unless the request says otherwise; the
        // SD90MAC fixes no motor, so the seed's default stays AC.
        if braking.motor.is_none() {
            braking.motor = preset_motor(&self.consist)?;
        }
        let vehicles = vehicles(self.consist, limits)?;
        let v0 = bounds::INITIAL_SPEED_KMH.check("initial_speed_kmh", self.initial_speed_kmh)?;
        let adhesion = self.adhesion.into_adhesion(limits)?;
        let track = self.track.unwrap_or_default().into_track(limits)?;
        let braking = braking.into_braking(track.steepest_fall_permille() < 0.0)?;
        let model = self.model.unwrap_or_default().into_options(limits)?;
        let output = self.output.unwrap_or_default().into_output(model.max_time_s, vehicles.len(), limits)?;
        let uncertainty = self.uncertainty.map(|u| u.into_uncertainty(limits)).transpose()?;
        Ok(Scenario {
            vehicles,
            initial_speed_mps: kmh_to_mps(v0),
            adhesion,
            braking,
            track,
            model,
            output,
            uncertainty,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn base() -> serde_json::Value {
        serde_json::from_str(include_str!("../../../examples/requests/notch2-three-cars.json")).unwrap()
    }

    fn parse(v: serde_json::Value) -> Result<Scenario, String> {
        let r: PredictRequest = serde_json::from_value(v).map_err(|e| e.to_string())?;
        r.into_scenario().map_err(|e| e.to_string())
    }

    #[test]
    fn base_request_parses_with_defaults() {
        let s = parse(base()).unwrap();
        assert_eq!(s.vehicles.len(), 3);
        assert!((s.initial_speed_mps - 15.0).abs() < 1e-12);
        assert!(s.braking.air_brake.is_some(), "DC defaults to the air brake on");
    }

    #[test]
    fn unknown_fields_are_rejected() {
        let mut v = base();
        v["initial_speed_kph"] = serde_json::json!(54);
        assert!(parse(v).unwrap_err().contains("initial_speed_kph"));
    }

    #[test]
    fn errors_name_field_and_bound() {
        let mut v = base();
        v["initial_speed_kmh"] = serde_json::json!(300);
        let e = parse(v).unwrap_err();
        assert!(e.contains("initial_speed_kmh") && e.contains("250"), "{e}");
        let mut v = base();
        v["adhesion"] = serde_json::json!({"constant": 1.5});
        assert!(parse(v).unwrap_err().contains("adhesion.constant"));
        let mut v = base();
        v["consist"] = serde_json::json!([]);
        assert!(parse(v).unwrap_err().starts_with("consist"));
        let mut v = base();
        v["consist"][1] = serde_json::json!({"vehicle": {"kind": "wagon", "carbody_mass_kg": -5}});
        assert!(parse(v).unwrap_err().contains("consist[1].vehicle.carbody_mass_kg"));
        let mut v = base();
        v["adhesion"] = serde_json::json!({"by_time_s": [[0, 0.3], [0, 0.2]]});
        assert!(parse(v).unwrap_err().contains("strictly increasing"));
        let mut v = base();
        v["consist"] = serde_json::json!([{"preset": "locomotive_sd90mac", "count": 30}]);
        assert!(parse(v).unwrap_err().contains("at most 24 locomotives"));
    }

    #[test]
    fn air_brake_null_turns_it_off() {
        let mut v = base();
        v["braking"]["air_brake"] = serde_json::Value::Null;
        assert!(parse(v).unwrap().braking.air_brake.is_none());
    }
}
