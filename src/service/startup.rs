//! Builds the router, binds the listener (port 0 works: [`Application::local_addr`] is the
//! address actually bound), serves, and shuts down gracefully within the configured bound.

use super::auth::require_bearer;
use super::cache::shared::SharedCacheError;
use super::cache::{cache_header, PredictionCache};
use super::configuration::Settings;
use super::error::{render_problems, ServiceError};
use super::held::{hold_responses, HeldResponses};
use super::listener;
use super::pool::{Pool, PoolBuildError};
use super::routes;
use super::state::{AppState, SharedState};
use super::telemetry::{drop_unsafe_request_id, metrics_handle, track_http};
use axum::extract::{DefaultBodyLimit, Request};
use axum::http::StatusCode;
use axum::middleware::{from_fn, from_fn_with_state};
use axum::routing::{get, post};
use axum::Router;
use std::net::SocketAddr;
use std::sync::atomic::Ordering;
use std::sync::Arc;
use tokio::net::TcpListener;
use tokio::sync::watch;
use tower::ServiceBuilder;
use tower_http::catch_panic::CatchPanicLayer;
use tower_http::request_id::{MakeRequestUuid, PropagateRequestIdLayer, SetRequestIdLayer};
use tower_http::timeout::TimeoutLayer;
use tower_http::trace::{DefaultOnResponse, TraceLayer};
use utoipa::OpenApi;
use utoipa_swagger_ui::SwaggerUi;

/// Why the service could not start or stopped abnormally.
#[derive(Debug, thiserror::Error)]
pub enum StartupError {
    /// The simulation pool could not be built.
    #[error(transparent)]
    Pool(#[from] PoolBuildError),
    /// Binding or serving failed.
    #[error("{context}: {source}")]
    Io {
        /// What was being done.
        context: String,
        /// The I/O error.
        source: std::io::Error,
    },
    /// The shared cache's Redis client could not be set up.
    #[error(transparent)]
    SharedCache(#[from] SharedCacheError),
    /// The OpenAPI document could not be serialized.
    #[error("OpenAPI document: {0}")]
    OpenApi(#[from] serde_json::Error),
}

/// Builds the shared state from the settings.
pub fn build_state(settings: Settings) -> Result<SharedState, StartupError> {
    let pool = Pool::new(
        settings.worker_threads(),
        settings.pool.queue,
        settings.simulation_budget(),
        settings.request_timeout(),
        settings.pool.retry_after_s,
    )?;
    let cache = PredictionCache::new(&settings.cache)?;
    let openapi_json = serde_json::to_value(routes::openapi::ApiDoc::openapi())?;
    let settings_held_limit = settings.server.max_held_response_bytes;
    Ok(Arc::new(AppState {
        limits: settings.request_limits(),
        settings,
        pool,
        cache,
        draining: Default::default(),
        openapi_json,
        held: Arc::new(HeldResponses::new(settings_held_limit)),
    }))
}

/// A handler's panic as a 500: logged once (with the panic's message) by [`ServiceError::log`].
fn answer_panic(panic: Box<dyn std::any::Any + Send + 'static>) -> axum::response::Response {
    let message = panic
        .downcast_ref::<String>()
        .map(String::as_str)
        .or_else(|| panic.downcast_ref::<&str>().copied())
        .unwrap_or("(not a string)");
    axum::response::IntoResponse::into_response(ServiceError::Internal(format!("a handler panicked: {message}")))
}

/// Wraps `routes` in the service's layers: request id (a client's only if bounded and plain,
/// see [`super::telemetry::acceptable_request_id`]), the request span and its INFO line,
/// metrics, problem rendering, panic containment and the whole-request timeout.
///
/// The trace layer's failure log is off (`on_failure(())`): every error response is logged
/// exactly once, by [`ServiceError::log`] (from the handler's error, the panic handler, or
/// [`render_problems`] for the request timeout), at the level that error deserves,
/// so a shed request writes one WARN line, not a WARN and an ERROR.
pub fn with_layers(routes: Router, timeout: std::time::Duration) -> Router {
    let layers = ServiceBuilder::new()
        .layer(from_fn(drop_unsafe_request_id))
        .layer(SetRequestIdLayer::x_request_id(MakeRequestUuid))
        .layer(
            TraceLayer::new_for_http()
                .make_span_with(|req: &Request| {
                    let id = req.headers().get("x-request-id").and_then(|v| v.to_str().ok()).unwrap_or("-");
                    tracing::info_span!("request", method = %req.method(), path = %req.uri().path(), request_id = %id)
                })
                .on_response(DefaultOnResponse::new().level(tracing::Level::INFO))
                .on_failure(()),
        )
        .layer(PropagateRequestIdLayer::x_request_id())
        .layer(from_fn(track_http))
        .layer(from_fn(render_problems))
        .layer(CatchPanicLayer::custom(answer_panic))
        .layer(TimeoutLayer::with_status_code(StatusCode::GATEWAY_TIMEOUT, timeout));
    routes.layer(layers)
}

/// The router with every route and layer.
pub fn router(state: SharedState) -> Router {
    let body_limit = state.settings.limits.max_body_bytes;
    let timeout = state.settings.request_timeout();
    // The simulation routes: behind the optional bearer-token check (a no-op while
    // `auth.tokens` is empty). Everything else stays open.
    // `x-cache` only where the answer is one prediction.
    let protected = Router::new()
        .route("/predict", post(routes::predict::post_predict).get(routes::predict::get_predict))
        .route_layer(from_fn(cache_header))
        .route("/predict/batch", post(routes::batch::post_batch))
        .route("/spacing", post(routes::spacing::post_spacing))
        .route("/enforcement", post(routes::enforcement::post_enforcement))
        .route_layer(from_fn_with_state(state.clone(), hold_responses))
        .route_layer(from_fn_with_state(state.clone(), require_bearer));
    let routes = Router::new()
        .merge(protected)
        .route("/healthz", get(routes::health::healthz))
        .route("/readyz", get(routes::health::readyz))
        .route("/metrics", get(routes::metrics::metrics))
        .route("/openapi.json", get(routes::openapi::openapi_json))
        .route("/dashboard", get(routes::dashboard::dashboard))
        .merge(SwaggerUi::new("/docs").config(utoipa_swagger_ui::Config::from("/openapi.json")))
        .fallback(|| async { ServiceError::NotFound })
        .method_not_allowed_fallback(|| async { ServiceError::MethodNotAllowed })
        .layer(DefaultBodyLimit::max(body_limit))
        .with_state(state);
    with_layers(routes, timeout)
}

/// Starts draining: readiness turns false, the listener stops accepting, in-flight requests
/// get `server.shutdown_grace_s` to finish.
#[derive(Clone)]
pub struct ShutdownHandle {
    tx: Arc<watch::Sender<bool>>,
    state: SharedState,
}

impl ShutdownHandle {
    /// Begins graceful shutdown (idempotent).
    pub fn shutdown(&self) {
        self.state.draining.store(true, Ordering::SeqCst);
        self.tx.send_replace(true);
    }
}

/// A bound, not yet running service.
pub struct Application {
    listener: TcpListener,
    addr: SocketAddr,
    state: SharedState,
    tx: Arc<watch::Sender<bool>>,
}

impl Application {
    /// Builds the state and binds `settings.server.bind`.
    pub async fn build(settings: Settings) -> Result<Self, StartupError> {
        let bind = settings.server.bind.clone();
        let state = build_state(settings)?;
        let _ = metrics_handle();
        // Logs once if a configured Redis does not answer; the service starts all the same.
        state.cache.shared_state(true).await;
        let listener = TcpListener::bind(&bind)
            .await
            .map_err(|source| StartupError::Io { context: format!("binding {bind}"), source })?;
        let addr = listener
            .local_addr()
            .map_err(|source| StartupError::Io { context: "reading local address".into(), source })?;
        let (tx, _) = watch::channel(false);
        Ok(Self { listener, addr, state, tx: Arc::new(tx) })
    }

    /// The address actually bound.
    pub fn local_addr(&self) -> SocketAddr {
        self.addr
    }

    /// The shared state (for tests and instrumentation).
    pub fn state(&self) -> SharedState {
        self.state.clone()
    }

    /// A handle that starts graceful shutdown.
    pub fn shutdown_handle(&self) -> ShutdownHandle {
        ShutdownHandle { tx: self.tx.clone(), state: self.state.clone() }
    }

    /// Serves until shut down, then drains within the grace period.
    pub async fn run_until_stopped(self) -> Result<(), StartupError> {
        let grace = self.state.settings.shutdown_grace();
        let app = router(self.state.clone());
        let mut rx2 = self.tx.subscribe();
        let limits = self.state.settings.connection_limits();
        tracing::info!(addr = %self.addr, http_threads = self.state.settings.http_threads(), threads = self.state.pool.threads(), capacity = self.state.pool.capacity(), sampled_capacity = self.state.pool.sampled_capacity(), max_connections = limits.max_connections, "listening");
        let server = listener::serve(self.listener, app, limits, self.tx.subscribe());
        tokio::pin!(server);
        let io = |source| StartupError::Io { context: "serving".into(), source };
        tokio::select! {
            r = &mut server => r.map_err(io)?,
            _ = async { rx2.wait_for(|stop| *stop).await.map(|_| ()) } => {
                tracing::info!(grace_s = grace.as_secs_f64(), "draining");
                match tokio::time::timeout(grace, &mut server).await {
                    Ok(r) => r.map_err(io)?,
                    Err(_) => tracing::warn!("shutdown grace elapsed with requests still in flight; exiting"),
                }
            }
        }
        tracing::info!("stopped");
        Ok(())
    }
}

/// Resolves on Ctrl-C or SIGTERM.
pub async fn shutdown_signal() {
    let ctrl_c = async {
        if let Err(e) = tokio::signal::ctrl_c().await {
            tracing::error!(error = %e, "cannot listen for Ctrl-C");
            std::future::pending::<()>().await;
        }
    };
    #[cfg(unix)]
    let term = async {
        match tokio::signal::unix::signal(tokio::signal::unix::SignalKind::terminate()) {
            Ok(mut s) => {
                s.recv().await;
            }
            Err(e) => {
                tracing::error!(error = %e, "cannot listen for SIGTERM");
                std::future::pending::<()>().await;
            }
        }
    };
    #[cfg(not(unix))]
    let term = std::future::pending::<()>();
    tokio::select! {
        _ = ctrl_c => tracing::info!("Ctrl-C received"),
        _ = term => tracing::info!("SIGTERM received"),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use axum::body::Body;
    use std::sync::Mutex;
    use std::time::Duration;
    use tower::ServiceExt;
    use tracing_subscriber::layer::{Context, SubscriberExt};
    use tracing_subscriber::Layer;

    /// Records the level and message of every event.
    #[derive(Clone, Default)]
    struct Capture(Arc<Mutex<Vec<(tracing::Level, String)>>>);

    struct Message(String);
    impl tracing::field::Visit for Message {
        fn record_debug(&mut self, field: &tracing::field::Field, value: &dyn std::fmt::Debug) {
            if field.name() == "message" {
                self.0 = format!("{value:?}");
            }
        }
    }

    impl<S: tracing::Subscriber> Layer<S> for Capture {
        fn on_event(&self, event: &tracing::Event<'_>, _: Context<'_, S>) {
            let mut m = Message(String::new());
            event.record(&mut m);
            if let Ok(mut v) = self.0.lock() {
                v.push((*event.metadata().level(), m.0));
            }
        }
    }

    /// The WARN and ERROR lines logged while answering one GET of `path`, and its status.
    async fn warnings_of(path: &str) -> (u16, Vec<(tracing::Level, String)>) {
        let app = with_layers(
            Router::new()
                .route("/shed", get(|| async { ServiceError::Overloaded { capacity: 1, retry_after_s: 1 } }))
                .route("/internal", get(|| async { ServiceError::Internal("injected".into()) }))
                .route(
                    "/panic",
                    get(|| async {
                        panic!("injected panic");
                        #[allow(unreachable_code)]
                        ()
                    }),
                )
                .route(
                    "/slow",
                    get(|| async {
                        tokio::time::sleep(Duration::from_secs(5)).await;
                        "late"
                    }),
                )
                .route(
                    "/invalid",
                    get(|| async {
                        ServiceError::Invalid(crate::api::RequestError { field: "f".into(), message: "m".into() })
                    }),
                ),
            Duration::from_millis(50),
        );
        let capture = Capture::default();
        let _guard = tracing::subscriber::set_default(tracing_subscriber::registry().with(capture.clone()));
        // Another test's thread may have cached a callsite's interest as "never" while no
        // subscriber of its own was set; ask every callsite again now that this one is.
        tracing::callsite::rebuild_interest_cache();
        let res = app.oneshot(Request::get(path).body(Body::empty()).expect("request")).await.expect("infallible");
        let lines = capture.0.lock().map(|v| v.clone()).unwrap_or_default();
        (res.status().as_u16(), lines.into_iter().filter(|(l, _)| *l <= tracing::Level::WARN).collect())
    }

    #[tokio::test]
    async fn each_failed_request_logs_one_line_at_its_own_level() {
        let (status, lines) = warnings_of("/shed").await;
        assert_eq!(status, 503);
        assert_eq!(lines, [(tracing::Level::WARN, "shedding: simulation pool full".to_string())], "{lines:?}");
        let (status, lines) = warnings_of("/internal").await;
        assert_eq!(status, 500);
        assert_eq!(lines, [(tracing::Level::ERROR, "internal error".to_string())], "{lines:?}");
        let (status, lines) = warnings_of("/panic").await;
        assert_eq!(status, 500);
        assert_eq!(lines, [(tracing::Level::ERROR, "internal error".to_string())], "{lines:?}");
        let (status, lines) = warnings_of("/slow").await;
        assert_eq!(status, 504);
        assert_eq!(lines, [(tracing::Level::WARN, "request timed out".to_string())], "{lines:?}");
        let (status, lines) = warnings_of("/invalid").await;
        assert_eq!(status, 422);
        assert!(lines.is_empty(), "a client's mistake is not a warning: {lines:?}");
    }
}
