//! `/healthz` (the process is alive), `/readyz` (database reachable, every migration applied,
//! not draining) and `/metrics` (Prometheus text format).

use axum::extract::State;
use axum::http::{header, StatusCode};
use axum::response::{IntoResponse, Response};
use axum::Json;
use serde_json::json;

use super::context::ApiContext;
use super::error::ApiError;

/// `GET /healthz`: 200 while the process serves requests.
pub async fn healthz() -> Json<serde_json::Value> {
    Json(json!({ "status": "ok" }))
}

/// `GET /readyz`: 200 when ready for traffic, 503 (with the reason) otherwise.
pub async fn readyz(State(ctx): State<ApiContext>) -> Response {
    if ctx.is_draining() {
        return ApiError::unavailable("draining: the coordinator is shutting down", 5)
            .into_response();
    }
    match dexgrasp_store::read::pending_migrations(&ctx.pool).await {
        Err(err) => {
            tracing::warn!(error = %err, "readiness: database check failed");
            ApiError::unavailable("the database is unreachable or not migrated yet", 5)
                .into_response()
        }
        Ok(pending) if !pending.is_empty() => {
            ApiError::unavailable(format!("migrations not applied yet: {pending:?}"), 5)
                .into_response()
        }
        Ok(_) => (StatusCode::OK, Json(json!({ "status": "ready" }))).into_response(),
    }
}

/// `GET /metrics`: every metric of the coordinator's registry.
pub async fn metrics(State(ctx): State<ApiContext>) -> Response {
    use prometheus::Encoder as _;
    let encoder = prometheus::TextEncoder::new();
    let mut body = Vec::new();
    if let Err(err) = encoder.encode(&ctx.registry.gather(), &mut body) {
        tracing::error!(error = %err, "cannot encode metrics");
        return ApiError::new(
            StatusCode::INTERNAL_SERVER_ERROR,
            "internal",
            "cannot encode metrics",
        )
        .into_response();
    }
    ([(header::CONTENT_TYPE, encoder.format_type().to_owned())], body).into_response()
}
