//! `GET /v1/stats[?batch=ID]`: the dataset table (objects, parts, grasps per style, mean Pen,
//! SPen, Q1, yield) for the whole dataset or one batch.

use axum::extract::{RawQuery, State};
use axum::http::HeaderMap;
use axum::Json;
use dexgrasp_store::read;
use serde_json::{json, Value};

use super::auth::{check, Access};
use super::batches::parse_uuid;
use super::context::ApiContext;
use super::error::{ApiError, ApiResult};
use super::query::QueryPairs;

/// `GET /v1/stats`.
pub async fn show(
    State(ctx): State<ApiContext>,
    headers: HeaderMap,
    RawQuery(raw): RawQuery,
) -> ApiResult<Json<Value>> {
    check(&ctx.config, &headers, Access::Read)?;
    let query = QueryPairs::parse(raw.as_deref(), &["batch"])?;
    let batch = query.get("batch").map(|b| parse_uuid("batch", b)).transpose()?;
    if let Some(id) = batch {
        if ctx.store.batch(id).await?.is_none() {
            return Err(ApiError::not_found("batch", id));
        }
    }
    let stats = read::dataset_stats(&ctx.pool, batch).await?;
    let styles: Vec<Value> = stats
        .styles
        .iter()
        .map(|s| {
            json!({
                "style": s.style,
                "grasps": s.grasps,
                "mean_pen_mm": s.mean_pen_mm,
                "mean_spen_mm": s.mean_spen_mm,
                "mean_q1": s.mean_q1,
                "candidates": s.candidates,
                "valid_candidates": s.valid_candidates,
                "yield": s.yield_ratio,
            })
        })
        .collect();
    Ok(Json(json!({
        "batch": stats.batch_id,
        "objects": stats.objects,
        "categories": stats.categories,
        "parts": stats.parts,
        "grasps": stats.grasps,
        "styles": styles,
    })))
}
