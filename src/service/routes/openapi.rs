//! `GET /openapi.json` (the generated OpenAPI 3.1 document) and the Swagger UI at `/docs`.

use crate::service::state::SharedState;
use axum::extract::State;
use utoipa::OpenApi;

/// The service's OpenAPI document, generated from the handlers and types.
#[derive(OpenApi)]
#[openapi(
    info(
        title = "ptc-brake",
        description = "Freight-train stopping-distance prediction. Errors are RFC 9457 application/problem+json.",
        license(name = "MIT")
    ),
    paths(
        super::predict::post_predict,
        super::predict::get_predict,
        super::batch::post_batch,
        super::spacing::post_spacing,
        super::health::healthz,
        super::health::readyz,
        super::metrics::metrics,
        openapi_json,
    ),
    tags(
        (name = "predict", description = "Stopping-distance predictions"),
        (name = "spacing", description = "Train spacing"),
        (name = "operations", description = "Health, readiness, metrics, API description"),
    )
)]
pub struct ApiDoc;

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
