//! REST metrics and the request guard (concurrency limit, timeout) every API route passes.
//!
//! Metrics (names per `docs/operations.md`): `dexgrasp_http_requests_total{route, method, status}`
//! and `dexgrasp_http_request_duration_seconds{route}` (seconds, time to response headers).

use std::panic::AssertUnwindSafe;
use std::time::Instant;

use axum::extract::{MatchedPath, Request, State};
use axum::http::StatusCode;
use axum::middleware::Next;
use axum::response::{IntoResponse, Response};
use futures::FutureExt;
use prometheus::{HistogramOpts, HistogramVec, IntCounterVec, Opts};

use super::context::ApiContext;
use super::error::ApiError;

/// The REST API's Prometheus metrics.
#[derive(Clone)]
pub struct RestMetrics {
    requests: IntCounterVec,
    duration: HistogramVec,
}

impl RestMetrics {
    /// Creates the metrics and registers them (a second registration in the same registry, as
    /// when two routers are built, reuses nothing and is ignored).
    pub fn register(registry: &prometheus::Registry) -> Self {
        let requests = IntCounterVec::new(
            Opts::new("dexgrasp_http_requests_total", "REST requests by route, method and status"),
            &["route", "method", "status"],
        )
        .expect("valid metric definition");
        let duration = HistogramVec::new(
            HistogramOpts::new(
                "dexgrasp_http_request_duration_seconds",
                "REST time to response headers, seconds",
            )
            .buckets(vec![0.001, 0.0025, 0.005, 0.01, 0.02, 0.05, 0.1, 0.25, 0.5, 1.0, 2.5, 10.0]),
            &["route"],
        )
        .expect("valid metric definition");
        let _ = registry.register(Box::new(requests.clone()));
        let _ = registry.register(Box::new(duration.clone()));
        Self { requests, duration }
    }

    fn record(&self, route: &str, method: &str, status: StatusCode, started: Instant) {
        self.requests.with_label_values(&[route, method, status.as_str()]).inc();
        self.duration.with_label_values(&[route]).observe(started.elapsed().as_secs_f64());
    }
}

fn route_of(request: &Request) -> String {
    request
        .extensions()
        .get::<MatchedPath>()
        .map(|p| p.as_str().to_owned())
        .unwrap_or_else(|| "unmatched".to_owned())
}

/// Records metrics only (for the probes).
pub async fn observe(State(ctx): State<ApiContext>, request: Request, next: Next) -> Response {
    let started = Instant::now();
    let route = route_of(&request);
    let method = request.method().as_str().to_owned();
    let response = next.run(request).await;
    ctx.metrics.record(&route, &method, response.status(), started);
    response
}

/// Concurrency limit (503 + `Retry-After` when full), response timeout (503 + `Retry-After`),
/// a 500 for a handler that panics, and metrics.
pub async fn guard(State(ctx): State<ApiContext>, request: Request, next: Next) -> Response {
    let started = Instant::now();
    let route = route_of(&request);
    let method = request.method().as_str().to_owned();
    let uri = request.uri();
    let uri_bytes = uri.path().len() + uri.query().map_or(0, str::len);
    let response = if uri_bytes > MAX_URI_BYTES {
        ApiError::uri_too_long(MAX_URI_BYTES).into_response()
    } else {
        limited(&ctx, request, next, &route).await
    };
    ctx.metrics.record(&route, &method, response.status(), started);
    response
}

/// Longest path plus query string an API route accepts, bytes; longer is a 414 in the API's
/// error shape. Every filter, id and cursor fits in a few hundred bytes; the HTTP layer's own
/// limit (about 64 KiB, answered with an empty 414) stays behind it.
pub const MAX_URI_BYTES: usize = 8 * 1024;

/// Runs `request` within the concurrency limit and the time limit.
async fn limited(ctx: &ApiContext, request: Request, next: Next, route: &str) -> Response {
    match ctx.limiter.clone().try_acquire_owned() {
        Err(_) => {
            ApiError::unavailable("the server is at its concurrent request limit; retry shortly", 1)
                .into_response()
        }
        Ok(permit) => {
            // A handler that panics (a bug: bad input is an error, never a panic) answers 500 in
            // the API's error shape instead of dropping the connection unanswered. A response
            // whose body is already streaming (an export) can only be cut off.
            let run = AssertUnwindSafe(next.run(request)).catch_unwind();
            match tokio::time::timeout(ctx.config.request_timeout, run).await {
                Ok(Ok(response)) => {
                    drop(permit);
                    response
                }
                Ok(Err(panic)) => {
                    let message = panic
                        .downcast_ref::<String>()
                        .map(String::as_str)
                        .or_else(|| panic.downcast_ref::<&str>().copied())
                        .unwrap_or("a panic without a message");
                    tracing::error!(%route, panic = message, "request handler panicked");
                    ApiError::new(StatusCode::INTERNAL_SERVER_ERROR, "internal", "internal error")
                        .into_response()
                }
                Err(_) => {
                    tracing::warn!(%route, "request timed out");
                    ApiError::unavailable("the request timed out; retry later", 5).into_response()
                }
            }
        }
    }
}
