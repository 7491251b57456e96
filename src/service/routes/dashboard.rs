//! `GET /dashboard`: a dispatcher's page (HTML, CSS and JavaScript embedded in the binary, no
//! network beyond this service). Its charts are drawn by uPlot 1.6.32 (MIT, Leon Sorokin;
//! `dashboard/uPlot.LICENSE`), vendored unmodified as `dashboard/uPlot.iife.min.js` and
//! `dashboard/uPlot.min.css` and inlined like the page's own script. The page calls the public
//! API from the browser (`/predict`, `/spacing`, `/enforcement`, `/openapi.json`, `/healthz`);
//! it has no endpoint of its own.

use axum::http::header::{CACHE_CONTROL, CONTENT_SECURITY_POLICY, CONTENT_TYPE, X_CONTENT_TYPE_OPTIONS};
use axum::response::IntoResponse;
use std::sync::LazyLock;

const TEMPLATE: &str = include_str!("dashboard/index.html");
const STYLE: &str = include_str!("dashboard/dashboard.css");
const SCRIPT: &str = include_str!("dashboard/dashboard.js");
const UPLOT_STYLE: &str = include_str!("dashboard/uPlot.min.css");
const UPLOT: &str = include_str!("dashboard/uPlot.iife.min.js");

/// The page with its stylesheets and scripts inlined, so one request loads everything.
static PAGE: LazyLock<String> = LazyLock::new(|| {
    TEMPLATE
        .replacen("/*@UPLOT_STYLE@*/", UPLOT_STYLE, 1)
        .replacen("/*@STYLE@*/", STYLE, 1)
        .replacen("/*@UPLOT@*/", UPLOT, 1)
        .replacen("/*@SCRIPT@*/", SCRIPT, 1)
});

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
    fn page_inlines_its_styles_and_scripts() {
        for marker in ["/*@UPLOT_STYLE@*/", "/*@STYLE@*/", "/*@UPLOT@*/", "/*@SCRIPT@*/"] {
            assert!(!PAGE.contains(marker), "{marker} left in the page");
        }
        assert!(PAGE.contains(STYLE) && PAGE.contains(SCRIPT) && PAGE.contains(UPLOT) && PAGE.contains(UPLOT_STYLE));
        // The vendored library would end the page's <script> element early.
        assert!(!UPLOT.contains("</script") && !SCRIPT.contains("</script"));
    }
}
