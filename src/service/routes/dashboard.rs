//! `GET /dashboard`: a dispatcher's page (HTML, CSS and JavaScript embedded in the binary, no
//! library, no network beyond this service). The page calls the public API from the browser
//! (`/predict`, `/spacing`, `/openapi.json`); it has no endpoint of its own.

use axum::http::header::{CACHE_CONTROL, CONTENT_SECURITY_POLICY, CONTENT_TYPE, X_CONTENT_TYPE_OPTIONS};
use axum::response::IntoResponse;
use std::sync::LazyLock;

const TEMPLATE: &str = include_str!("dashboard/index.html");
const STYLE: &str = include_str!("dashboard/dashboard.css");
const SCRIPT: &str = include_str!("dashboard/dashboard.js");

/// The page with its stylesheet and script inlined, so one request loads everything.
static PAGE: LazyLock<String> =
    LazyLock::new(|| TEMPLATE.replacen("/*@STYLE@*/", STYLE, 1).replacen("/*@SCRIPT@*/", SCRIPT, 1));

/// The browser may load nothing from elsewhere and talk to nothing but this origin: the page
/// works offline, and a stray external reference fails loudly (a console error) instead of
/// leaking a request.
pub const CONTENT_SECURITY: &str = "default-src 'none'; script-src 'unsafe-inline'; style-src 'unsafe-inline'; \
     connect-src 'self'; img-src 'self' data:; base-uri 'none'; form-action 'none'; frame-ancestors 'none'";

/// The dispatch dashboard.
pub async fn dashboard() -> impl IntoResponse {
    (
        [
            (CONTENT_TYPE, "text/html; charset=utf-8"),
            (CONTENT_SECURITY_POLICY, CONTENT_SECURITY),
            (X_CONTENT_TYPE_OPTIONS, "nosniff"),
            (CACHE_CONTROL, "no-cache"),
        ],
        PAGE.as_str(),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn page_inlines_its_style_and_script() {
        assert!(!PAGE.contains("/*@STYLE@*/") && !PAGE.contains("/*@SCRIPT@*/"));
        assert!(PAGE.contains(STYLE) && PAGE.contains(SCRIPT));
    }
}
