//! `GET /v1/grasps` (filters, keyset pagination with an opaque cursor) and `GET /v1/grasps/{id}`.
//!
//! A grasp is its `dexgrasp_format::GraspRecord` JSON (the field names of the CLI's JSON Lines)
//! with `id`, `object_id` and `batch_id` added. Pages are in id order; since ids only grow, a
//! client paging while other batches insert sees every grasp that existed when it started
//! exactly once (rows committed later may or may not appear, never twice).

use axum::extract::{Path, RawQuery, State};
use axum::http::{header, HeaderMap};
use axum::response::{IntoResponse, Response};
use dexgrasp_hand::{Finger, Style};
use dexgrasp_store::read::{self, GraspFilter, JsonLayout};

use super::auth::{check, Access};
use super::batches::limit_of;
use super::context::ApiContext;
use super::cursor;
use super::error::{ApiError, ApiResult};
use super::query::QueryPairs;

/// Filter parameters of `/v1/grasps` and `/v1/export`.
pub const FILTER_PARAMS: [&str; 9] =
    ["object", "batch", "category", "part", "style", "finger", "min_q1", "max_pen_mm", "valid"];

/// Default page size of `/v1/grasps`.
pub const DEFAULT_LIMIT: u32 = 100;

/// Builds the store filter from query parameters (400 on malformed values). Styles and fingers
/// are closed vocabularies: a name outside them is a 400 naming the accepted ones (not an empty
/// page), and names match case-insensitively (`WRAP` is `wrap`).
pub fn filter_of(query: &QueryPairs) -> ApiResult<GraspFilter> {
    let uuid = |key: &str| -> ApiResult<Option<uuid::Uuid>> {
        query
            .get(key)
            .map(|v| {
                uuid::Uuid::parse_str(v).map_err(|_| {
                    ApiError::bad_request(format!("query parameter `{key}`: `{v}` is not a UUID"))
                })
            })
            .transpose()
    };
    Ok(GraspFilter {
        object_id: uuid("object")?,
        batch_id: uuid("batch")?,
        category: query.get("category").map(str::to_owned),
        part: query.get("part").map(str::to_owned),
        style: query
            .get("style")
            .map(|v| {
                v.parse::<Style>().map(|s| s.as_str().to_owned()).map_err(|_| {
                    ApiError::bad_request(format!(
                        "query parameter `style`: `{v}` is not `wrap` or `pinch`"
                    ))
                })
            })
            .transpose()?,
        fingers: query
            .all("finger")
            .iter()
            .map(|v| {
                v.parse::<Finger>().map(|f| f.as_str().to_owned()).map_err(|_| {
                    ApiError::bad_request(format!(
                        "query parameter `finger`: `{v}` is not a finger (hint: one of {})",
                        Finger::ALL.map(Finger::as_str).join(", ")
                    ))
                })
            })
            .collect::<ApiResult<_>>()?,
        min_q1: query.finite("min_q1")?,
        max_pen_mm: query.finite("max_pen_mm")?,
        valid: query.parsed("valid", "`true` or `false`")?,
    })
}

fn json_response(body: impl IntoResponse) -> Response {
    ([(header::CONTENT_TYPE, "application/json")], body).into_response()
}

/// `GET /v1/grasps?…&limit=&cursor=` → `{"items": [...], "next_cursor": "…" | null}`.
pub async fn list(
    State(ctx): State<ApiContext>,
    headers: HeaderMap,
    RawQuery(raw): RawQuery,
) -> ApiResult<Response> {
    check(&ctx.config, &headers, Access::Read)?;
    let mut allowed = FILTER_PARAMS.to_vec();
    allowed.extend(["limit", "cursor"]);
    let query = QueryPairs::parse(raw.as_deref(), &allowed)?;
    let filter = filter_of(&query)?;
    let limit = limit_of(&query, DEFAULT_LIMIT)?;
    let scope = cursor::scope("grasps", &query.selection());
    let after = match query.get("cursor") {
        None => None,
        Some(c) => Some(
            cursor::decode(&scope, c)?
                .parse::<i64>()
                .map_err(|_| ApiError::bad_request("invalid cursor"))?,
        ),
    };
    // Written as text straight from the result rows (packed records straight to JSON): no
    // record is built and serialised.
    // Sized for a page of candidate records (~0.45 kB of JSON each); pages of validated
    // records (~3.2 kB) grow it.
    let mut body = Vec::with_capacity(64 + limit as usize * 512);
    body.extend_from_slice(b"{\"items\":[");
    let page =
        read::grasp_page_json(&ctx.pool, &filter, after, limit, true, JsonLayout::Array, &mut body)
            .await?;
    body.extend_from_slice(b"],\"next_cursor\":");
    match page.last_id.filter(|_| page.count == limit as usize) {
        Some(last) => {
            body.push(b'"');
            body.extend_from_slice(cursor::encode(&scope, &last.to_string()).as_bytes());
            body.push(b'"');
        }
        None => body.extend_from_slice(b"null"),
    }
    body.push(b'}');
    Ok(json_response(body))
}

/// `GET /v1/grasps/{id}`.
pub async fn show(
    State(ctx): State<ApiContext>,
    headers: HeaderMap,
    Path(id): Path<String>,
) -> ApiResult<Response> {
    check(&ctx.config, &headers, Access::Read)?;
    let parsed: i64 = id.parse().map_err(|_| ApiError::not_found("grasp", &id))?;
    let row = read::grasp_by_id(&ctx.pool, parsed)
        .await?
        .ok_or_else(|| ApiError::not_found("grasp", &id))?;
    Ok(json_response(row.api_json()))
}
