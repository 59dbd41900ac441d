//! `GET /v1/batches` (keyset pages in creation order), `GET /v1/batches/{id}` (progress),
//! `POST /v1/batches/{id}/cancel` and `POST /v1/batches/{id}/requeue` (dead jobs back to the
//! queue). The upload, `POST /v1/batches`, is in [`super::upload`].

use axum::extract::{Path, RawQuery, State};
use axum::http::{HeaderMap, StatusCode};
use axum::Json;
use chrono::{DateTime, Utc};
use dexgrasp_store::read::{self, BatchProgress, BatchSummary};
use dexgrasp_store::RequeueScope;
use serde_json::{json, Value};
use uuid::Uuid;

use super::auth::{check, Access};
use super::context::ApiContext;
use super::cursor;
use super::error::{ApiError, ApiResult};
use super::query::QueryPairs;

/// Default page size of listings.
pub const DEFAULT_LIMIT: u32 = 100;

/// Parses a path id.
pub fn parse_uuid(what: &str, id: &str) -> ApiResult<Uuid> {
    Uuid::parse_str(id).map_err(|_| ApiError::not_found(what, id))
}

/// The page size of `query` (`limit`, default [`DEFAULT_LIMIT`]): any positive integer, however
/// many digits it has, capped at the store's [`read::MAX_PAGE_SIZE`].
pub fn limit_of(query: &QueryPairs, default: u32) -> ApiResult<u32> {
    let Some(value) = query.get("limit") else { return Ok(default) };
    let digits = value.strip_prefix('+').unwrap_or(value);
    if digits.is_empty() || !digits.bytes().all(|b| b.is_ascii_digit()) {
        return Err(ApiError::bad_request(format!(
            "query parameter `limit`: `{value}` is not a positive integer"
        )));
    }
    let significant = digits.trim_start_matches('0');
    if significant.is_empty() {
        return Err(ApiError::bad_request("query parameter `limit` must be at least 1"));
    }
    Ok(significant.parse::<u32>().map_or(read::MAX_PAGE_SIZE, |n| n.min(read::MAX_PAGE_SIZE)))
}

/// A batch summary as JSON.
pub fn summary_json(batch: &BatchSummary) -> Value {
    json!({
        "id": batch.id,
        "name": batch.name,
        "state": batch.state,
        "priority": batch.priority,
        "options": batch.options,
        "objects": batch.objects,
        "created_at": batch.created_at,
        "cancelled_at": batch.cancelled_at,
    })
}

/// A batch's progress as JSON (what `dexgrasp status` shows).
pub fn progress_json(progress: &BatchProgress) -> Value {
    let mut doc = summary_json(&progress.batch);
    let mut jobs = serde_json::Map::new();
    for state in ["available", "running", "completed", "dead", "cancelled"] {
        jobs.insert(state.into(), json!(progress.jobs_by_state.get(state).copied().unwrap_or(0)));
    }
    jobs.insert("total".into(), json!(progress.jobs_by_state.values().sum::<i64>()));
    doc["objects"] = json!({
        "total": progress.batch.objects,
        "prepared": progress.objects_prepared,
        "failed": progress.objects_failed,
    });
    doc["jobs"] = Value::Object(jobs);
    doc["jobs_by_kind"] = json!(progress.jobs_by_kind);
    doc["grasps"] = json!(progress.grasps);
    doc["failures"] = progress
        .failures
        .iter()
        .map(|f| {
            json!({
                "job_id": f.job_id,
                "kind": f.kind,
                "object_id": f.object_id,
                "object": f.object_name,
                "error": f.error,
                "failures": f.failures,
            })
        })
        .collect();
    doc
}

/// `GET /v1/batches?limit=&cursor=`.
pub async fn list(
    State(ctx): State<ApiContext>,
    headers: HeaderMap,
    RawQuery(raw): RawQuery,
) -> ApiResult<Json<Value>> {
    check(&ctx.config, &headers, Access::Read)?;
    let query = QueryPairs::parse(raw.as_deref(), &["limit", "cursor"])?;
    let limit = limit_of(&query, DEFAULT_LIMIT)?;
    let scope = cursor::scope("batches", &[]);
    let after = match query.get("cursor") {
        None => None,
        Some(c) => Some(decode_batch_key(&cursor::decode(&scope, c)?)?),
    };
    let page = read::batch_page(&ctx.pool, after, limit).await?;
    let next = (page.len() == limit as usize).then(|| {
        let (at, id) = page[page.len() - 1].key();
        cursor::encode(&scope, &format!("{}|{id}", at.to_rfc3339()))
    });
    Ok(Json(json!({
        "items": page.iter().map(summary_json).collect::<Vec<_>>(),
        "next_cursor": next,
    })))
}

fn decode_batch_key(key: &str) -> ApiResult<(DateTime<Utc>, Uuid)> {
    let invalid = || ApiError::bad_request("invalid cursor");
    let (at, id) = key.split_once('|').ok_or_else(invalid)?;
    let at = DateTime::parse_from_rfc3339(at).map_err(|_| invalid())?.with_timezone(&Utc);
    Ok((at, Uuid::parse_str(id).map_err(|_| invalid())?))
}

/// The batch `id` names, after the token check: 404 for a malformed or unknown id.
async fn authorised_batch(
    ctx: &ApiContext,
    headers: &HeaderMap,
    access: Access,
    id: &str,
) -> ApiResult<(Uuid, BatchProgress)> {
    check(&ctx.config, headers, access)?;
    let id = parse_uuid("batch", id)?;
    let progress = read::batch_progress(&ctx.pool, id)
        .await?
        .ok_or_else(|| ApiError::not_found("batch", id))?;
    Ok((id, progress))
}

/// `GET /v1/batches/{id}`: progress.
pub async fn show(
    State(ctx): State<ApiContext>,
    headers: HeaderMap,
    Path(id): Path<String>,
) -> ApiResult<Json<Value>> {
    let (_, progress) = authorised_batch(&ctx, &headers, Access::Read, &id).await?;
    Ok(Json(progress_json(&progress)))
}

/// `POST /v1/batches/{id}/cancel`: 200 with what was cancelled; 409 when the batch already
/// finished (nothing left to cancel) — cancelling a cancelled batch again is a harmless 200.
pub async fn cancel(
    State(ctx): State<ApiContext>,
    headers: HeaderMap,
    Path(id): Path<String>,
) -> ApiResult<Json<Value>> {
    let (id, progress) = authorised_batch(&ctx, &headers, Access::Operator, &id).await?;
    if matches!(progress.batch.state.as_str(), "completed" | "completed_with_errors") {
        return Err(ApiError::new(
            StatusCode::CONFLICT,
            "conflict",
            format!(
                "batch `{id}` has already finished ({}); nothing to cancel",
                progress.batch.state
            ),
        ));
    }
    let report = ctx.store.cancel_batch(id).await?;
    tracing::info!(batch = %id, queued = report.queued, running = report.running, "batch cancelled");
    Ok(Json(json!({ "id": id, "state": "cancelled", "cancelled_jobs": {
        "queued": report.queued, "running": report.running } })))
}

/// `POST /v1/batches/{id}/requeue`: every dead job of the batch back to the queue.
pub async fn requeue(
    State(ctx): State<ApiContext>,
    headers: HeaderMap,
    Path(id): Path<String>,
) -> ApiResult<Json<Value>> {
    let (id, progress) = authorised_batch(&ctx, &headers, Access::Operator, &id).await?;
    if progress.batch.state == "cancelled" {
        return Err(ApiError::new(
            StatusCode::CONFLICT,
            "conflict",
            format!("batch `{id}` is cancelled; its jobs cannot be requeued"),
        ));
    }
    let requeued = ctx.store.requeue_dead(RequeueScope::Batch(id)).await?;
    tracing::info!(batch = %id, requeued, "dead jobs requeued");
    Ok(Json(json!({ "id": id, "requeued": requeued })))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn limit(raw: &str) -> ApiResult<u32> {
        limit_of(&QueryPairs::parse(Some(raw), &["limit"]).expect("parses"), DEFAULT_LIMIT)
    }

    #[test]
    fn any_positive_page_size_is_accepted_and_capped() {
        assert_eq!(limit_of(&QueryPairs::default(), 7).unwrap(), 7);
        for (raw, expected) in [
            ("limit=1", 1),
            ("limit=007", 7),
            ("limit=%2B5", 5),
            ("limit=1000", read::MAX_PAGE_SIZE),
            ("limit=1001", read::MAX_PAGE_SIZE),
            ("limit=4294967296", read::MAX_PAGE_SIZE),
            ("limit=99999999999999999999999999", read::MAX_PAGE_SIZE),
        ] {
            assert_eq!(limit(raw).unwrap(), expected, "{raw}");
        }
        for raw in
            ["limit=0", "limit=000", "limit=-1", "limit=1.5", "limit=1e3", "limit=ten", "limit=%2B"]
        {
            let err = limit(raw).expect_err(raw);
            assert_eq!(err.status, StatusCode::BAD_REQUEST, "{raw}");
            assert!(err.message.contains("`limit`"), "{raw}: {}", err.message);
        }
    }
}
