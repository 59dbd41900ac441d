//! The dataset REST API (axum), versioned under `/v1`, described by `GET /openapi.json`.
//! `docs/api.md` is the reference for clients.
//!
//! One file per resource: [`batches`] (list, progress, cancel, requeue) with [`upload`] (the
//! multipart batch upload), [`objects`], [`grasps`], [`export`], [`stats`], [`health`] (liveness,
//! readiness, metrics) and [`openapi`]. Every route answers errors in one shape
//! (`{"error": {"code", "message"}}`, see [`error`]), has a body limit, a response timeout, and
//! the `/v1` routes share one concurrency limit beyond which they answer 503 with `Retry-After`.
//!
//! *Invariant*: a batch upload stores everything or nothing (one store transaction, after every
//! object parsed).

pub mod auth;
pub mod batches;
pub mod config;
pub mod context;
pub mod cursor;
pub mod error;
pub mod export;
pub mod grasps;
pub mod health;
pub mod linger;
pub mod listener;
pub mod metrics;
pub mod objects;
pub mod openapi;
pub mod query;
pub mod stats;
mod tempdir;
pub mod upload;

use axum::extract::DefaultBodyLimit;
use axum::routing::{get, post};
use axum::Router;

pub use config::RestConfig;
pub use context::ApiContext;
pub use error::{ApiError, ApiResult};
pub use listener::RestListener;

/// The REST routes for the coordinator, served on `listen`.
pub fn router(state: crate::AppState) -> Router {
    router_with(ApiContext::from_app_state(&state))
}

/// The REST routes over an explicit context (what [`router`] builds from the app state).
pub fn router_with(ctx: ApiContext) -> Router {
    let limit = ctx.config.max_body_bytes;
    let upload_limit = ctx.config.max_upload_bytes.saturating_add(64 * 1024);
    let api = Router::new()
        .route(
            "/v1/batches",
            get(batches::list).post(upload::create).layer(DefaultBodyLimit::max(upload_limit)),
        )
        .route("/v1/batches/{id}", get(batches::show))
        .route("/v1/batches/{id}/cancel", post(batches::cancel))
        .route("/v1/batches/{id}/requeue", post(batches::requeue))
        .route("/v1/objects", get(objects::list))
        .route("/v1/objects/{id}", get(objects::show))
        .route("/v1/objects/{id}/mesh", get(objects::mesh))
        .route("/v1/grasps", get(grasps::list))
        .route("/v1/grasps/{id}", get(grasps::show))
        .route("/v1/stats", get(stats::show))
        .route("/v1/export", get(export::stream))
        .route("/openapi.json", get(openapi::serve))
        .fallback(not_found)
        .layer(DefaultBodyLimit::max(limit))
        .route_layer(axum::middleware::from_fn_with_state(ctx.clone(), metrics::guard))
        // Outermost, so that every early answer (the concurrency guard's 503 too) lingers.
        .layer(axum::middleware::map_request(move |request: axum::extract::Request| async move {
            linger::lingering(request, upload_limit as u64)
        }));
    // Probes and metrics stay outside the concurrency limit: an overloaded coordinator must still
    // answer its liveness probe.
    let probes = Router::new()
        .route("/healthz", get(health::healthz))
        .route("/readyz", get(health::readyz))
        .route("/metrics", get(health::metrics))
        .layer(DefaultBodyLimit::max(limit))
        .route_layer(axum::middleware::from_fn_with_state(ctx.clone(), metrics::observe));
    // Outermost of all: every error answer, axum's own rejections included, in the one shape.
    api.merge(probes).layer(axum::middleware::from_fn(error::in_error_shape)).with_state(ctx)
}

async fn not_found(uri: axum::http::Uri) -> ApiError {
    ApiError::new(
        axum::http::StatusCode::NOT_FOUND,
        "not_found",
        format!("no route `{}` (hint: GET /openapi.json lists every route)", uri.path()),
    )
}
