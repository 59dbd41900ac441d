//! `GET /v1/export?<grasp filters>`: the selection as JSON Lines (`application/x-ndjson`), one
//! grasp per line in id order, streamed in keyset chunks so memory stays bounded by one chunk
//! whatever the size of the selection. Lines are the objects `GET /v1/grasps` returns.
//!
//! The first chunk is read before answering, so a bad filter or an unreachable database is a
//! proper error status. Once streaming has started the status is 200; a database failure
//! mid-way aborts the body (the client sees a broken transfer, never a silently short file).

use axum::body::Body;
use axum::extract::{RawQuery, State};
use axum::http::{header, HeaderMap};
use axum::response::{IntoResponse, Response};
use dexgrasp_store::read::{self, GraspFilter, JsonLayout, JsonPage};
use dexgrasp_store::PgPool;

use super::auth::{check, Access};
use super::context::ApiContext;
use super::error::ApiResult;
use super::grasps::{filter_of, FILTER_PARAMS};
use super::query::QueryPairs;

enum Next {
    /// A chunk already written (the first, read before answering) and the page it was.
    Written(Vec<u8>, JsonPage),
    After(i64),
    Done,
}

struct Export {
    pool: PgPool,
    filter: GraspFilter,
    chunk: u32,
    next: Next,
}

/// `GET /v1/export`.
pub async fn stream(
    State(ctx): State<ApiContext>,
    headers: HeaderMap,
    RawQuery(raw): RawQuery,
) -> ApiResult<Response> {
    check(&ctx.config, &headers, Access::Read)?;
    let query = QueryPairs::parse(raw.as_deref(), &FILTER_PARAMS)?;
    let filter = filter_of(&query)?;
    let chunk = ctx.config.export_chunk.max(1);
    let (first, page) = read_chunk(&ctx.pool, &filter, None, chunk).await?;
    let export = Export { pool: ctx.pool.clone(), filter, chunk, next: Next::Written(first, page) };
    let body = futures::stream::unfold(export, |mut export| async move {
        let (text, page) = match std::mem::replace(&mut export.next, Next::Done) {
            Next::Done => return None,
            Next::Written(text, page) => (text, page),
            Next::After(after) => {
                match read_chunk(&export.pool, &export.filter, Some(after), export.chunk).await {
                    Ok(written) => written,
                    Err(err) => {
                        tracing::error!(error = %err, "export aborted by a database error");
                        return Some((Err(std::io::Error::other(err.to_string())), export));
                    }
                }
            }
        };
        if page.count == 0 {
            return None;
        }
        if let Some(last) = page.last_id.filter(|_| page.count == export.chunk as usize) {
            export.next = Next::After(last);
        }
        Some((Ok::<_, std::io::Error>(text), export))
    });
    Ok(([(header::CONTENT_TYPE, "application/x-ndjson")], Body::from_stream(body)).into_response())
}

/// One chunk of the export as JSON Lines text.
async fn read_chunk(
    pool: &PgPool,
    filter: &GraspFilter,
    after: Option<i64>,
    chunk: u32,
) -> Result<(Vec<u8>, JsonPage), dexgrasp_store::StoreError> {
    // `grasp_page_json` sizes the text for the chunk from its first grasp.
    let mut text = Vec::new();
    let page =
        read::grasp_page_json(pool, filter, after, chunk, false, JsonLayout::Lines, &mut text)
            .await?;
    Ok((text, page))
}
