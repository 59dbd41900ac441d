//! REST metrics and the request guard (concurrency limit, timeout) every API route passes.
//!
//! Metrics (names per `docs/operations.md`): `dexgrasp_http_requests_total{route, method, status}`
//! and `dexgrasp_http_request_duration_seconds{route}` (seconds, time to response headers).

use std::time::Instant;

use axum::extract::{MatchedPath, Request, State};
use axum::http::StatusCode;
use axum::middleware::Next;
use axum::response::{IntoResponse, Response};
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
/// and metrics.
pub async fn guard(State(ctx): State<ApiContext>, request: Request, next: Next) -> Response {
    let started = Instant::now();
    let route = route_of(&request);
    let method = request.method().as_str().to_owned();
    let response = match ctx.limiter.clone().try_acquire_owned() {
        Err(_) => {
            ApiError::unavailable("the server is at its concurrent request limit; retry shortly", 1)
                .into_response()
        }
        Ok(permit) => {
            match tokio::time::timeout(ctx.config.request_timeout, next.run(request)).await {
                Ok(response) => {
                    drop(permit);
                    response
                }
                Err(_) => {
                    tracing::warn!(%route, "request timed out");
                    ApiError::unavailable("the request timed out; retry later", 5).into_response()
                }
            }
        }
    };
    ctx.metrics.record(&route, &method, response.status(), started);
    response
}
