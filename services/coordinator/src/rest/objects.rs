//! `GET /v1/objects` (filters `batch`, `category`; keyset pages), `GET /v1/objects/{id}`
//! (transform, parts with OBB and category, the prepare job's summary such as principal
//! direction and convex piece count) and `GET /v1/objects/{id}/mesh` (the normalised mesh).

use std::fmt::Write as _;

use axum::body::{Body, Bytes};
use axum::extract::{Path, RawQuery, State};
use axum::http::{header, HeaderMap, StatusCode};
use axum::response::{IntoResponse, Response};
use axum::Json;
use dexgrasp_store::read::{self, ObjectFilter, ObjectSummary};
use serde_json::{json, Value};

use super::auth::{check, Access};
use super::batches::{limit_of, parse_uuid, DEFAULT_LIMIT};
use super::context::ApiContext;
use super::cursor;
use super::error::{ApiError, ApiResult};
use super::query::QueryPairs;

fn summary_json(o: &ObjectSummary) -> Value {
    json!({
        "id": o.id,
        "batch_id": o.batch_id,
        "name": o.name,
        "category": o.category,
        "parts": o.parts,
        "grasps": o.grasps,
        "prepared": o.prepared_at.is_some(),
        "prepared_at": o.prepared_at,
        "created_at": o.created_at,
    })
}

/// `GET /v1/objects?batch=&category=&limit=&cursor=`.
pub async fn list(
    State(ctx): State<ApiContext>,
    headers: HeaderMap,
    RawQuery(raw): RawQuery,
) -> ApiResult<Json<Value>> {
    check(&ctx.config, &headers, Access::Read)?;
    let query = QueryPairs::parse(raw.as_deref(), &["batch", "category", "limit", "cursor"])?;
    let filter = ObjectFilter {
        batch_id: query
            .get("batch")
            .map(|b| {
                uuid::Uuid::parse_str(b).map_err(|_| {
                    ApiError::bad_request(format!("query parameter `batch`: `{b}` is not a UUID"))
                })
            })
            .transpose()?,
        category: query.get("category").map(str::to_owned),
    };
    let limit = limit_of(&query, DEFAULT_LIMIT)?;
    let scope = cursor::scope("objects", &query.selection());
    let after = match query.get("cursor") {
        None => None,
        Some(c) => Some(
            uuid::Uuid::parse_str(&cursor::decode(&scope, c)?)
                .map_err(|_| ApiError::bad_request("invalid cursor"))?,
        ),
    };
    let page = read::object_page(&ctx.pool, &filter, after, limit).await?;
    let next = (page.len() == limit as usize)
        .then(|| cursor::encode(&scope, &page[page.len() - 1].id.to_string()));
    Ok(Json(json!({
        "items": page.iter().map(summary_json).collect::<Vec<_>>(),
        "next_cursor": next,
    })))
}

/// `GET /v1/objects/{id}`.
pub async fn show(
    State(ctx): State<ApiContext>,
    headers: HeaderMap,
    Path(id): Path<String>,
) -> ApiResult<Json<Value>> {
    check(&ctx.config, &headers, Access::Read)?;
    let id = parse_uuid("object", &id)?;
    let object = ctx.store.object(id).await?.ok_or_else(|| ApiError::not_found("object", id))?;
    let parts: Vec<Value> = object
        .parts
        .iter()
        .map(|p| json!({ "name": p.name, "category": p.category, "obb": p.obb, "info": p.info }))
        .collect();
    Ok(Json(json!({
        "id": object.id,
        "batch_id": object.batch_id,
        "name": object.name,
        "category": object.category,
        "mesh_sha256": object.mesh.to_hex(),
        "labels_sha256": object.labels.map(|d| d.to_hex()),
        "part_names": object.part_names,
        "prepared": object.prepared.is_some(),
        "transform": object.transform,
        "info": object.info,
        "parts": parts,
    })))
}

/// `GET /v1/objects/{id}/mesh`: the object's mesh in its normalised frame (metres), as Wavefront
/// OBJ with one `g` group per part of the mesh file's own structure.
///
/// The transform is the one the prepare job stored; before preparation it is computed the same
/// way (`dexgrasp_mesh::normalisation`, DexGraspNet 3.0's diagonal clipping). Per-face label
/// files uploaded with the object are not re-applied here (approximation: groups come from the
/// mesh file).
pub async fn mesh(
    State(ctx): State<ApiContext>,
    headers: HeaderMap,
    Path(id): Path<String>,
) -> ApiResult<Response> {
    check(&ctx.config, &headers, Access::Read)?;
    let id = parse_uuid("object", &id)?;
    let object = ctx.store.object(id).await?.ok_or_else(|| ApiError::not_found("object", id))?;
    // Waits for a place before the stored mesh is fetched; the place goes with the conversion,
    // which a timed-out request does not stop, so abandoned downloads cannot pile up parses.
    let place = ctx.mesh_conversions.clone().acquire_owned().await.map_err(|_| {
        ApiError::new(StatusCode::INTERNAL_SERVER_ERROR, "internal", "mesh conversions closed")
    })?;
    let artifact = ctx.store.get_artifact(object.mesh).await?.ok_or_else(|| {
        ApiError::new(StatusCode::INTERNAL_SERVER_ERROR, "internal", "the object's mesh is missing")
    })?;
    let transform = object.transform.clone();
    let name = object.name.clone();
    // The place comes back with the text: a request that timed out meanwhile drops both.
    let (obj, place) = tokio::task::spawn_blocking(move || {
        (normalised_obj(&artifact.data, transform, &name), place)
    })
    .await
    .map_err(|_| {
        ApiError::new(StatusCode::INTERNAL_SERVER_ERROR, "internal", "mesh task failed")
    })?;
    let obj = obj?;
    let disposition = format!("attachment; filename=\"{}.obj\"", sanitize(&object.name));
    Ok((
        [
            (header::CONTENT_TYPE, "model/obj".to_owned()),
            (header::CONTENT_DISPOSITION, disposition),
            (header::CONTENT_LENGTH, obj.len().to_string()),
        ],
        holding_its_place(obj, place),
    )
        .into_response())
}

/// Bytes of the OBJ text handed to the connection at a time.
const MESH_CHUNK: usize = 64 * 1024;

/// `text` as a body of [`MESH_CHUNK`] slices that keeps `place` until its last slice is taken:
/// a client that reads slowly keeps its conversion place meanwhile, so no more than
/// `max_concurrent_mesh_conversions` texts are held at once, however slowly they are read.
fn holding_its_place(text: String, place: tokio::sync::OwnedSemaphorePermit) -> Body {
    let text = Bytes::from(text);
    let chunks = futures::stream::unfold((text, 0, place), |(text, at, place)| async move {
        if at >= text.len() {
            return None;
        }
        let end = (at + MESH_CHUNK).min(text.len());
        let chunk = text.slice(at..end);
        Some((Ok::<_, std::convert::Infallible>(chunk), (text, end, place)))
    });
    Body::from_stream(chunks)
}

fn sanitize(name: &str) -> String {
    name.chars()
        .map(|c| if c.is_ascii_alphanumeric() || "-_.".contains(c) { c } else { '_' })
        .collect()
}

fn normalised_obj(bytes: &[u8], stored: Option<Value>, name: &str) -> ApiResult<String> {
    let internal = |m: String| ApiError::new(StatusCode::INTERNAL_SERVER_ERROR, "internal", m);
    let dir = super::tempdir::TempDir::new()
        .map_err(|e| internal(format!("temporary directory: {e}")))?;
    // An extension the loader does not know: the format is sniffed from the content.
    let path = dir.path().join("mesh.upload");
    std::fs::write(&path, bytes).map_err(|e| internal(format!("temporary file: {e}")))?;
    let options = dexgrasp_mesh::LoadOptions { mesh_only: true, ..Default::default() };
    let loaded = dexgrasp_mesh::load_object(&path, &options)
        .map_err(|e| internal(format!("the stored mesh no longer loads: {e}")))?;
    let (scale, translation) = match stored
        .and_then(|v| serde_json::from_value::<dexgrasp_format::ObjectTransform>(v).ok())
    {
        Some(t) => (t.scale, t.translation),
        None => {
            let t = dexgrasp_mesh::normalisation(&loaded.mesh, loaded.real_size)
                .map_err(|e| internal(format!("normalisation: {e}")))?;
            (t.scale, [t.translation.x, t.translation.y, t.translation.z])
        }
    };
    let mesh = &loaded.mesh;
    let mut out = String::with_capacity(mesh.vertices.len() * 40 + mesh.faces.len() * 24);
    let _ = writeln!(out, "# {name}: normalised frame, metres (p = {scale} * p_raw + t)");
    for v in &mesh.vertices {
        let p = [
            scale * v.x + translation[0],
            scale * v.y + translation[1],
            scale * v.z + translation[2],
        ];
        let _ = writeln!(out, "v {} {} {}", p[0], p[1], p[2]);
    }
    for (part, part_name) in mesh.part_names.iter().enumerate() {
        let _ = writeln!(out, "g {part_name}");
        for (face, &face_part) in mesh.faces.iter().zip(&mesh.face_parts) {
            if face_part as usize == part {
                let _ = writeln!(out, "f {} {} {}", face[0] + 1, face[1] + 1, face[2] + 1);
            }
        }
    }
    Ok(out)
}
