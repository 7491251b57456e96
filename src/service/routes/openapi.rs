//! `GET /openapi.json` (the generated OpenAPI 3.1 document) and the Swagger UI at `/docs`.

use super::predict::{query_bounds, query_open_bounds};
use crate::api::{bounds, Limits};
use crate::service::state::SharedState;
use axum::extract::State;
use utoipa::openapi::{RefOr, Schema};
use utoipa::{Modify, OpenApi};

/// The service's OpenAPI document, generated from the handlers and types.
#[derive(OpenApi)]
#[openapi(
    info(
        title = "ptc-brake",
        description = "Freight-train stopping-distance prediction. Errors are RFC 9457 application/problem+json.",
        license(name = "MIT")
    ),
    modifiers(&ServiceBounds, &BearerScheme, &RequestExamples),
    paths(
        super::predict::post_predict,
        super::predict::get_predict,
        super::batch::post_batch,
        super::spacing::post_spacing,
        super::enforcement::post_enforcement,
        super::health::healthz,
        super::health::readyz,
        super::metrics::metrics,
        openapi_json,
    ),
    tags(
        (name = "predict", description = "Stopping-distance predictions"),
        (name = "spacing", description = "Train spacing"),
        (name = "ptc", description = "Targets and braking curves for an enforcement algorithm"),
        (name = "operations", description = "Health, readiness, metrics, API description"),
    )
)]
pub struct ApiDoc;

/// The bounds the service enforces, written into the derived schemas: every number of the
/// request from [`bounds`] (at the default limits), the GET query parameters, and a consist and
/// a batch list at least one entry.
pub struct ServiceBounds;

impl Modify for ServiceBounds {
    fn modify(&self, openapi: &mut utoipa::openapi::OpenApi) {
        let limits = Limits::default();
        // What it cannot place, tests/bounds.rs reports (a bound the schema would not show).
        let _missing = bounds::apply(openapi, &limits);
        let get = openapi.paths.paths.get_mut("/predict").and_then(|p| p.get.as_mut());
        for p in get.and_then(|op| op.parameters.as_mut()).into_iter().flatten() {
            let RefOr::T(p) = p else { continue };
            let found = query_bounds(&limits).into_iter().find(|(name, _, _)| *name == p.name);
            if let (Some((_, lo, hi)), Some(RefOr::T(Schema::Object(o)))) = (found, p.schema.as_mut()) {
                o.minimum = Some(bounds::number(lo));
                o.maximum = Some(bounds::number(hi));
            }
            let open = query_open_bounds().into_iter().find(|(name, _, _)| *name == p.name);
            if let (Some((_, lo, hi)), Some(RefOr::T(Schema::Object(o)))) = (open, p.schema.as_mut()) {
                o.exclusive_minimum = Some(bounds::number(lo));
                o.exclusive_maximum = Some(bounds::number(hi));
            }
        }
        let request = openapi.components.as_mut().and_then(|c| c.schemas.get_mut("PredictRequest"));
        if let Some(RefOr::T(Schema::Object(o))) = request {
            if let Some(RefOr::T(Schema::Array(a))) = o.properties.get_mut("consist") {
                a.min_items = Some(1);
            }
        }
        let batch = openapi
            .paths
            .paths
            .get_mut("/predict/batch")
            .and_then(|p| p.post.as_mut())
            .and_then(|op| match op.request_body.as_mut() {
                Some(RefOr::T(b)) => Some(b),
                _ => None,
            })
            .and_then(|b| match b.content.get_mut("application/json") {
                Some(RefOr::T(c)) => c.schema.as_mut(),
                _ => None,
            });
        if let Some(RefOr::T(Schema::Array(a))) = batch {
            a.min_items = Some(1);
        }
    }
}

/// Example bodies for the POST operations, from `examples/requests/` (the files the README and
/// docs/service.md post, so the document's examples are ones the tests run).
pub struct RequestExamples;

const NOTCH_THREE_CARS: &str = include_str!("../../../examples/requests/notch2-three-cars.json");
const MRAC_FOUR_CARS: &str = include_str!("../../../examples/requests/mrac-ac-four-cars.json");
const AIRBRAKE_DP: &str = include_str!("../../../examples/requests/airbrake-dp-150.json");
const MRAC_FOUR_CARS_UNCERTAIN: &str = include_str!("../../../examples/requests/mrac-ac-four-cars-uncertain.json");
const ENFORCEMENT: &str = include_str!("../../../examples/requests/enforcement-notch-three-cars.json");

/// An example's name, summary and value.
type NamedExample = (&'static str, &'static str, serde_json::Value);

impl Modify for RequestExamples {
    fn modify(&self, openapi: &mut utoipa::openapi::OpenApi) {
        use utoipa::openapi::example::ExampleBuilder;
        let parse = |text: &str| serde_json::from_str::<serde_json::Value>(text).unwrap_or_default();
        let (notch, mrac) = (parse(NOTCH_THREE_CARS), parse(MRAC_FOUR_CARS));
        let (uncertain, enforcement) = (parse(MRAC_FOUR_CARS_UNCERTAIN), parse(ENFORCEMENT));
        let spacing = serde_json::json!({"follower": mrac, "gap_m": 2500, "safety_margin_m": 100});
        let spacing_ptc = serde_json::json!({"follower": uncertain, "leader": uncertain, "gap_m": 600,
            "safety_margin_m": 100, "mode": "relative", "confidence": 0.95});
        let examples: [(&str, Vec<NamedExample>); 4] = [
            (
                "/predict",
                vec![
                    ("notch2_three_cars", "Section 4.5.1: notch 2, 54 km/h, μ 0.4 (about 257 m)", notch.clone()),
                    ("mrac_ac_four_cars", "Chapter 5: MRAC, AC motors, four cars", mrac.clone()),
                    (
                        "airbrake_dp_150",
                        "A full-service air-brake application on a 2+98+1+49 distributed-power train",
                        parse(AIRBRAKE_DP),
                    ),
                    (
                        "mrac_ac_four_cars_uncertain",
                        "The same with uncertain adhesion, mass and brake force: quantiles at 0.5 and 0.95",
                        uncertain.clone(),
                    ),
                ],
            ),
            ("/predict/batch", vec![("two_questions", "Two requests in one list", serde_json::json!([notch, mrac]))]),
            (
                "/spacing",
                vec![
                    ("standing_obstacle", "A follower 2.5 km behind a standing obstacle", spacing),
                    (
                        "uncertain_pair",
                        "Two uncertain trains at 0.95, the leader credited at its 0.05 quantile",
                        spacing_ptc,
                    ),
                ],
            ),
            (
                "/enforcement",
                vec![("stop_target_on_a_descent", "A stop target 900 m ahead on a descent, at 0.9", enforcement)],
            ),
        ];
        for (path, list) in examples {
            let op = openapi.paths.paths.get_mut(path).and_then(|p| p.post.as_mut());
            let body = match op.and_then(|op| op.request_body.as_mut()) {
                Some(RefOr::T(b)) => b,
                _ => continue,
            };
            if let Some(RefOr::T(c)) = body.content.get_mut("application/json") {
                for (name, summary, value) in list {
                    let e = ExampleBuilder::new().summary(summary).value(Some(value)).build();
                    c.examples.insert(name.to_string(), RefOr::T(e));
                }
            }
        }
    }
}

/// The optional bearer-token scheme of the simulation routes (`auth.tokens`).
pub struct BearerScheme;

impl Modify for BearerScheme {
    fn modify(&self, openapi: &mut utoipa::openapi::OpenApi) {
        use utoipa::openapi::security::{HttpAuthScheme, HttpBuilder, SecurityScheme};
        let scheme = HttpBuilder::new()
            .scheme(HttpAuthScheme::Bearer)
            .description(Some("Only when the service is configured with `auth.tokens`; off by default."))
            .build();
        if let Some(c) = openapi.components.as_mut() {
            c.add_security_scheme("bearer", SecurityScheme::Http(scheme));
        }
    }
}

/// The document as pretty JSON with a trailing newline: what `ptc-brake openapi` prints and
/// `openapi/openapi.json` holds.
pub fn openapi_pretty_json() -> String {
    let mut s = ApiDoc::openapi().to_pretty_json().unwrap_or_else(|e| format!("{{\"error\": \"{e}\"}}"));
    s.push('\n');
    s
}

/// This document.
#[utoipa::path(
    get,
    path = "/openapi.json",
    tag = "operations",
    responses((status = 200, description = "The OpenAPI 3.1 document", body = Object))
)]
pub async fn openapi_json(State(state): State<SharedState>) -> axum::Json<serde_json::Value> {
    axum::Json(state.openapi_json.clone())
}
