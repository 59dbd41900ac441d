//! `GET /openapi.json`: the API described as an OpenAPI 3.1 document, built by hand from
//! [`OPERATIONS`] and [`schemas`]. Every parameter is typed (ids as UUIDs or integers, styles
//! and fingers as their closed vocabularies, numbers, booleans, the page size's range) and every
//! JSON response has a schema, errors included, so that clients can be generated from it and
//! responses checked against it. The end-to-end tests check that every route the router serves
//! is listed here, that every listed operation is served, and that every response they receive
//! has a status its operation lists and a body its schema accepts.

use axum::extract::State;
use axum::Json;
use dexgrasp_hand::{Finger, Style};
use serde_json::{json, Map, Value};

use super::context::ApiContext;

/// Who may call an operation.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Auth {
    /// No token.
    None,
    /// The read token when reads are gated.
    Read,
    /// The operator token.
    Operator,
}

/// The type of a parameter's value, as the handlers parse it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Kind {
    /// A UUID (batch and object ids).
    Uuid,
    /// A grasp id: a positive 64-bit integer.
    GraspId,
    /// Any text but the empty one, matched exactly.
    Text,
    /// The page size: any positive integer, capped at [`dexgrasp_store::read::MAX_PAGE_SIZE`].
    PageSize,
    /// An opaque cursor.
    Cursor,
    /// `wrap` or `pinch`.
    Style,
    /// Finger names, repeated or comma-separated.
    Fingers,
    /// A finite number.
    Number,
    /// `true` or `false`.
    Boolean,
}

impl Kind {
    /// The parameter's JSON Schema.
    pub fn schema(self) -> Value {
        match self {
            Kind::Uuid => json!({ "type": "string", "format": "uuid" }),
            Kind::GraspId => json!({ "type": "integer", "format": "int64", "minimum": 1 }),
            Kind::Text | Kind::Cursor => json!({ "type": "string", "minLength": 1 }),
            Kind::PageSize => json!({
                "type": "integer", "minimum": 1, "default": super::grasps::DEFAULT_LIMIT,
            }),
            Kind::Style => json!({ "type": "string", "enum": styles() }),
            Kind::Fingers => json!({
                "type": "array",
                "items": { "type": "string", "enum": fingers() },
            }),
            Kind::Number => json!({ "type": "number" }),
            Kind::Boolean => json!({ "type": "boolean" }),
        }
    }
}

/// The finger names of the `finger` filter and of `contact_fingers`, as the hand crate has them.
fn fingers() -> [&'static str; 6] {
    Finger::ALL.map(Finger::as_str)
}

/// The grasp styles, as the hand crate has them.
fn styles() -> [&'static str; 2] {
    Style::ALL.map(Style::as_str)
}

/// One query parameter.
#[derive(Debug, Clone, Copy)]
pub struct Param {
    /// Its name.
    pub name: &'static str,
    /// What it selects.
    pub description: &'static str,
    /// Its type.
    pub kind: Kind,
}

const fn param(name: &'static str, description: &'static str, kind: Kind) -> Param {
    Param { name, description, kind }
}

/// One documented operation.
#[derive(Debug, Clone, Copy)]
pub struct Operation {
    /// HTTP method, lowercase.
    pub method: &'static str,
    /// Path template (`{id}` parameters).
    pub path: &'static str,
    /// One-line summary.
    pub summary: &'static str,
    /// Query parameters.
    pub query: &'static [Param],
    /// Response media type on success.
    pub produces: &'static str,
    /// Success status.
    pub success: u16,
    /// The success body's schema in `components/schemas`, for JSON responses.
    pub response: Option<&'static str>,
    /// Authentication.
    pub auth: Auth,
}

impl Operation {
    /// The type of the `{id}` path parameter, if the path has one.
    pub fn id_kind(&self) -> Option<Kind> {
        self.path.contains("{id}").then(|| {
            if self.path.starts_with("/v1/grasps/") {
                Kind::GraspId
            } else {
                Kind::Uuid
            }
        })
    }

    /// Whether a call needs a token: writes always do, reads when `reads_gated`.
    pub fn needs_token(&self, reads_gated: bool) -> bool {
        match self.auth {
            Auth::None => false,
            Auth::Read => reads_gated,
            Auth::Operator => true,
        }
    }

    /// The error statuses the operation can answer, with their descriptions: every `/v1`
    /// route and the document itself pass the request guard (bad input, body and URI limits,
    /// concurrency limit and timeout, a handler's fault); the probes only their own. Reads
    /// answer 401 only when `reads_gated` (public reads take any token or none).
    pub fn error_statuses(&self, reads_gated: bool) -> Vec<(u16, &'static str)> {
        let mut out = Vec::new();
        match self.path {
            "/healthz" => return out,
            "/readyz" => return vec![(503, "not ready: database, migrations or draining")],
            "/metrics" => return vec![(500, "metrics cannot be encoded")],
            _ => {}
        }
        if self.path.starts_with("/v1/") {
            out.push((400, "bad input"));
        }
        if self.needs_token(reads_gated) {
            out.push((401, "missing or wrong token"));
        }
        if self.auth == Auth::Operator {
            out.push((403, "token not allowed to write, or writes disabled"));
        }
        if self.path.contains("{id}") {
            out.push((404, "unknown id"));
        } else if self.path == "/v1/stats" {
            out.push((404, "unknown batch"));
        }
        if self.path.ends_with("/cancel") || self.path.ends_with("/requeue") {
            out.push((409, "conflicts with the batch's state"));
        }
        out.push((413, "body over the route's limit"));
        out.push((414, "path and query string over 8 KiB"));
        if self.method == "post" && self.path == "/v1/batches" {
            out.push((422, "some objects cannot be used; nothing stored"));
        }
        out.push((500, "a fault of the server"));
        out.push((503, "overloaded, timed out or unavailable; see Retry-After"));
        out
    }
}

const PAGE: [Param; 2] = [
    param("limit", "page size (default 100; larger than 1000 is taken as 1000)", Kind::PageSize),
    param(
        "cursor",
        "opaque `next_cursor` of the previous page, with the same filters",
        Kind::Cursor,
    ),
];

const GRASP_FILTERS: [Param; 9] = [
    param("object", "object id", Kind::Uuid),
    param("batch", "batch id", Kind::Uuid),
    param("category", "object category", Kind::Text),
    param("part", "part name", Kind::Text),
    param("style", "`wrap` or `pinch` (any case)", Kind::Style),
    param(
        "finger",
        "contacting fingers (any case); repeat (or comma-separate) to require several",
        Kind::Fingers,
    ),
    param("min_q1", "minimum Ferrari–Canny ε", Kind::Number),
    param("max_pen_mm", "maximum penetration depth, mm", Kind::Number),
    param("valid", "`true` or `false`", Kind::Boolean),
];

const GRASP_LIST: [Param; 11] = [
    GRASP_FILTERS[0],
    GRASP_FILTERS[1],
    GRASP_FILTERS[2],
    GRASP_FILTERS[3],
    GRASP_FILTERS[4],
    GRASP_FILTERS[5],
    GRASP_FILTERS[6],
    GRASP_FILTERS[7],
    GRASP_FILTERS[8],
    PAGE[0],
    PAGE[1],
];

const OBJECT_LIST: [Param; 4] = [
    param("batch", "batch id", Kind::Uuid),
    param("category", "object category", Kind::Text),
    PAGE[0],
    PAGE[1],
];

const JSON: &str = "application/json";

/// Every operation of the API.
pub const OPERATIONS: &[Operation] = &[
    Operation {
        method: "post",
        path: "/v1/batches",
        summary: "Upload a batch (multipart: `manifest` + `file` fields)",
        query: &[],
        produces: JSON,
        success: 201,
        response: Some("BatchCreated"),
        auth: Auth::Operator,
    },
    Operation {
        method: "get",
        path: "/v1/batches",
        summary: "List batches in creation order",
        query: &PAGE,
        produces: JSON,
        success: 200,
        response: Some("BatchPage"),
        auth: Auth::Read,
    },
    Operation {
        method: "get",
        path: "/v1/batches/{id}",
        summary: "A batch's progress: objects and jobs by state, grasps, failures",
        query: &[],
        produces: JSON,
        success: 200,
        response: Some("BatchProgress"),
        auth: Auth::Read,
    },
    Operation {
        method: "post",
        path: "/v1/batches/{id}/cancel",
        summary: "Cancel a batch",
        query: &[],
        produces: JSON,
        success: 200,
        response: Some("BatchCancelled"),
        auth: Auth::Operator,
    },
    Operation {
        method: "post",
        path: "/v1/batches/{id}/requeue",
        summary: "Requeue a batch's dead jobs",
        query: &[],
        produces: JSON,
        success: 200,
        response: Some("BatchRequeued"),
        auth: Auth::Operator,
    },
    Operation {
        method: "get",
        path: "/v1/objects",
        summary: "List objects",
        query: &OBJECT_LIST,
        produces: JSON,
        success: 200,
        response: Some("ObjectPage"),
        auth: Auth::Read,
    },
    Operation {
        method: "get",
        path: "/v1/objects/{id}",
        summary: "An object: transform, parts with OBB and category, summary",
        query: &[],
        produces: JSON,
        success: 200,
        response: Some("Object"),
        auth: Auth::Read,
    },
    Operation {
        method: "get",
        path: "/v1/objects/{id}/mesh",
        summary: "The object's normalised mesh (Wavefront OBJ)",
        query: &[],
        produces: "model/obj",
        success: 200,
        response: None,
        auth: Auth::Read,
    },
    Operation {
        method: "get",
        path: "/v1/grasps",
        summary: "Query grasps (keyset pages)",
        query: &GRASP_LIST,
        produces: JSON,
        success: 200,
        response: Some("GraspPage"),
        auth: Auth::Read,
    },
    Operation {
        method: "get",
        path: "/v1/grasps/{id}",
        summary: "One grasp",
        query: &[],
        produces: JSON,
        success: 200,
        response: Some("Grasp"),
        auth: Auth::Read,
    },
    Operation {
        method: "get",
        path: "/v1/stats",
        summary: "The dataset table (whole dataset or `batch`)",
        query: &[param("batch", "batch id", Kind::Uuid)],
        produces: JSON,
        success: 200,
        response: Some("Stats"),
        auth: Auth::Read,
    },
    Operation {
        method: "get",
        path: "/v1/export",
        summary: "Export a selection as JSON Lines (streamed), one `Grasp` per line",
        query: &GRASP_FILTERS,
        produces: "application/x-ndjson",
        success: 200,
        response: None,
        auth: Auth::Read,
    },
    Operation {
        method: "get",
        path: "/healthz",
        summary: "Liveness",
        query: &[],
        produces: JSON,
        success: 200,
        response: Some("Status"),
        auth: Auth::None,
    },
    Operation {
        method: "get",
        path: "/readyz",
        summary: "Readiness: database, migrations, not draining",
        query: &[],
        produces: JSON,
        success: 200,
        response: Some("Status"),
        auth: Auth::None,
    },
    Operation {
        method: "get",
        path: "/metrics",
        summary: "Prometheus metrics",
        query: &[],
        produces: "text/plain",
        success: 200,
        response: None,
        auth: Auth::None,
    },
    Operation {
        method: "get",
        path: "/openapi.json",
        summary: "This document",
        query: &[],
        produces: JSON,
        success: 200,
        response: Some("Document"),
        auth: Auth::None,
    },
];

fn operation_id(method: &str, path: &str) -> String {
    format!("{method}{}", path.replace(['/', '{', '}', '.'], "_"))
}

/// An OpenAPI link: the success body of operation `from` (`"method path"`) holds, at the JSON
/// pointer `pointer`, the value of parameter `parameter` of operation `to`, so that clients and
/// stateful testers can follow it.
struct Link {
    from: &'static str,
    name: &'static str,
    to: &'static str,
    parameter: &'static str,
    pointer: &'static str,
}

const fn link(
    from: &'static str,
    name: &'static str,
    to: &'static str,
    parameter: &'static str,
    pointer: &'static str,
) -> Link {
    Link { from, name, to, parameter, pointer }
}

const LINKS: &[Link] = &[
    link("post /v1/batches", "GetBatch", "get /v1/batches/{id}", "id", "/id"),
    link("post /v1/batches", "CancelBatch", "post /v1/batches/{id}/cancel", "id", "/id"),
    link("post /v1/batches", "RequeueBatch", "post /v1/batches/{id}/requeue", "id", "/id"),
    link("post /v1/batches", "GetObject", "get /v1/objects/{id}", "id", "/objects/0/id"),
    link("get /v1/batches", "GetBatch", "get /v1/batches/{id}", "id", "/items/0/id"),
    link("get /v1/batches", "BatchStats", "get /v1/stats", "batch", "/items/0/id"),
    link("get /v1/objects", "GetObject", "get /v1/objects/{id}", "id", "/items/0/id"),
    link("get /v1/objects", "GetObjectMesh", "get /v1/objects/{id}/mesh", "id", "/items/0/id"),
    link("get /v1/objects/{id}", "ObjectGrasps", "get /v1/grasps", "object", "/id"),
    link("get /v1/grasps", "GetGrasp", "get /v1/grasps/{id}", "id", "/items/0/id"),
    link("get /v1/grasps/{id}", "GetObject", "get /v1/objects/{id}", "id", "/object_id"),
];

fn links_of(op: &Operation) -> Option<Value> {
    let from = format!("{} {}", op.method, op.path);
    let links: Map<String, Value> = LINKS
        .iter()
        .filter(|link| link.from == from)
        .map(|link| {
            let (method, path) = link.to.split_once(' ').unwrap_or(("get", link.to));
            let expression = format!("$response.body#{}", link.pointer);
            let value = json!({ "operationId": operation_id(method, path),
                                "parameters": { link.parameter: expression } });
            (link.name.to_owned(), value)
        })
        .collect();
    (!links.is_empty()).then_some(Value::Object(links))
}

fn schema_ref(name: &str) -> Value {
    json!({ "$ref": format!("#/components/schemas/{name}") })
}

/// The operation's parameters: the `{id}` path parameter, then its query parameters.
fn parameters(op: &Operation) -> Vec<Value> {
    let mut out = Vec::new();
    if let Some(kind) = op.id_kind() {
        out.push(json!({ "name": "id", "in": "path", "required": true, "schema": kind.schema() }));
    }
    for p in op.query {
        let mut parameter = json!({
            "name": p.name, "in": "query", "required": false,
            "description": p.description, "schema": p.kind.schema(),
        });
        if p.kind == Kind::Fingers {
            parameter["style"] = json!("form");
            parameter["explode"] = json!(true);
        }
        out.push(parameter);
    }
    out
}

/// The OpenAPI document of a coordinator whose reads are public or, when `reads_gated`, need
/// the read (or operator) token.
pub fn document(reads_gated: bool) -> Value {
    let mut paths = Map::new();
    for op in OPERATIONS {
        let mut responses = Map::new();
        let content = match op.response {
            Some(name) => json!({ op.produces: { "schema": schema_ref(name) } }),
            None => json!({ op.produces: { "schema": { "type": "string" } } }),
        };
        let mut success = json!({ "description": "success", "content": content });
        if let Some(links) = links_of(op) {
            success["links"] = links;
        }
        responses.insert(op.success.to_string(), success);
        for (status, description) in op.error_statuses(reads_gated) {
            responses.insert(
                status.to_string(),
                json!({ "description": description,
                        "content": { JSON: { "schema": schema_ref("Error") } } }),
            );
        }
        let mut operation = json!({
            "summary": op.summary,
            "operationId": operation_id(op.method, op.path),
            "parameters": parameters(op),
            "responses": responses,
        });
        if op.needs_token(reads_gated) {
            operation["security"] = json!([{ "bearer": [] }]);
        }
        if op.method == "post" && op.path == "/v1/batches" {
            operation["requestBody"] = json!({ "required": true, "content": { "multipart/form-data": {
                "schema": { "type": "object", "required": ["manifest"], "properties": {
                    "manifest": schema_ref("BatchManifest"),
                    "file": { "type": "array", "items": { "type": "string", "format": "binary" } } } },
                "encoding": { "manifest": { "contentType": JSON },
                              "file": { "contentType": "application/octet-stream" } } } } });
        }
        let entry = paths.entry(op.path.to_owned()).or_insert_with(|| json!({}));
        entry[op.method] = operation;
    }
    json!({
        "openapi": "3.1.0",
        "info": { "title": "dexgrasp dataset API", "version": env!("CARGO_PKG_VERSION") },
        "paths": paths,
        "components": {
            "securitySchemes": { "bearer": { "type": "http", "scheme": "bearer" } },
            "schemas": schemas(),
        }
    })
}

/// An object with exactly these properties, of which `required` must be present.
fn closed(required: &[&str], properties: Value) -> Value {
    json!({ "type": "object", "required": required, "properties": properties,
            "additionalProperties": false })
}

fn nullable(schema: Value) -> Value {
    json!({ "oneOf": [schema, { "type": "null" }] })
}

/// The response bodies' schemas (JSON Schema 2020-12, as OpenAPI 3.1 has it). Records follow
/// `dexgrasp_format::GraspRecord` field for field (`docs/formats.md`); free-form documents
/// stored as the jobs wrote them (options, summaries, boxes) are objects.
pub fn schemas() -> Value {
    let uuid = json!({ "type": "string", "format": "uuid" });
    let time = json!({ "type": "string", "format": "date-time" });
    let count = json!({ "type": "integer", "minimum": 0 });
    let text = json!({ "type": "string" });
    let number = json!({ "type": "number" });
    let vec3 = json!({ "type": "array", "items": number, "minItems": 3, "maxItems": 3 });
    let by_name = json!({ "type": "object", "additionalProperties": number });
    let free = json!({ "type": "object" });
    let cursor = nullable(text.clone());
    let batch_state =
        json!({ "enum": ["queued", "running", "completed", "completed_with_errors", "cancelled"] });
    let page = |item: &str| {
        closed(
            &["items", "next_cursor"],
            json!({ "items": { "type": "array", "items": schema_ref(item) }, "next_cursor": cursor }),
        )
    };
    let batch_fields = json!({
        "id": uuid, "name": text, "state": batch_state, "priority": { "type": "integer" },
        "options": free, "objects": count, "created_at": time, "cancelled_at": nullable(time.clone()),
    });
    let mut progress_fields = batch_fields.clone();
    progress_fields["objects"] = closed(
        &["total", "prepared", "failed"],
        json!({ "total": count, "prepared": count, "failed": count }),
    );
    progress_fields["jobs"] = closed(
        &["available", "running", "completed", "dead", "cancelled", "total"],
        json!({ "available": count, "running": count, "completed": count, "dead": count,
                "cancelled": count, "total": count }),
    );
    progress_fields["jobs_by_kind"] = json!({ "type": "object",
        "additionalProperties": { "type": "object", "additionalProperties": count } });
    progress_fields["grasps"] = count.clone();
    progress_fields["failures"] = json!({ "type": "array", "items": closed(
        &["job_id", "kind", "object_id", "object", "error", "failures"],
        json!({ "job_id": { "type": "integer" }, "kind": text, "object_id": nullable(uuid.clone()),
                "object": nullable(text.clone()), "error": text, "failures": count }),
    ) });
    let batch_required =
        ["id", "name", "state", "priority", "options", "objects", "created_at", "cancelled_at"];
    let mut progress_required = batch_required.to_vec();
    progress_required.extend(["jobs", "jobs_by_kind", "grasps", "failures"]);
    let style_row = closed(
        &[
            "style",
            "grasps",
            "mean_pen_mm",
            "mean_spen_mm",
            "mean_q1",
            "candidates",
            "valid_candidates",
            "yield",
        ],
        json!({ "style": text, "grasps": count, "mean_pen_mm": nullable(number.clone()),
                "mean_spen_mm": nullable(number.clone()), "mean_q1": nullable(number.clone()),
                "candidates": count, "valid_candidates": count, "yield": nullable(number.clone()) }),
    );
    json!({
        "Error": closed(&["error"], json!({ "error": closed(&["code", "message"], json!({
            "code": text, "message": text,
            "details": { "type": "array", "items": closed(&["object", "error"],
                json!({ "object": text, "error": text })) } })) })),
        "Status": closed(&["status"], json!({ "status": { "enum": ["ok", "ready"] } })),
        "Document": { "type": "object", "required": ["openapi", "paths"] },
        "BatchCreated": closed(&["id", "name", "state", "objects", "jobs"], json!({
            "id": uuid, "name": text, "state": { "const": "queued" }, "jobs": count,
            "objects": { "type": "array", "items": closed(&["id", "name", "category", "parts"],
                json!({ "id": uuid, "name": text, "category": text,
                        "parts": { "type": "array", "items": text } })) } })),
        "Batch": closed(&batch_required, batch_fields),
        "BatchPage": page("Batch"),
        "BatchProgress": closed(&progress_required, progress_fields),
        "BatchCancelled": closed(&["id", "state", "cancelled_jobs"], json!({
            "id": uuid, "state": { "const": "cancelled" },
            "cancelled_jobs": closed(&["queued", "running"],
                json!({ "queued": count, "running": count })) })),
        "BatchRequeued": closed(&["id", "requeued"], json!({ "id": uuid, "requeued": count })),
        "ObjectSummary": closed(
            &["id", "batch_id", "name", "category", "parts", "grasps", "prepared", "prepared_at",
              "created_at"],
            json!({ "id": uuid, "batch_id": uuid, "name": text, "category": text, "parts": count,
                    "grasps": count, "prepared": { "type": "boolean" },
                    "prepared_at": nullable(time.clone()), "created_at": time })),
        "ObjectPage": page("ObjectSummary"),
        "Object": closed(
            &["id", "batch_id", "name", "category", "mesh_sha256", "labels_sha256", "part_names",
              "prepared", "transform", "info", "parts"],
            json!({ "id": uuid, "batch_id": uuid, "name": text, "category": text,
                    "mesh_sha256": { "type": "string", "pattern": "^[0-9a-f]{64}$" },
                    "labels_sha256": nullable(json!({ "type": "string", "pattern": "^[0-9a-f]{64}$" })),
                    "part_names": { "type": "array", "items": text },
                    "prepared": { "type": "boolean" },
                    "transform": nullable(schema_ref("ObjectTransform")),
                    "info": {},
                    "parts": { "type": "array", "items": closed(&["name", "category", "obb", "info"],
                        json!({ "name": text, "category": text, "obb": nullable(free.clone()),
                                "info": {} })) } })),
        "ObjectTransform": closed(&["scale", "translation"],
            json!({ "scale": number, "translation": vec3 })),
        "Wrist": closed(&["translation", "quat_wxyz"], json!({
            "translation": vec3,
            "quat_wxyz": { "type": "array", "items": number, "minItems": 4, "maxItems": 4 } })),
        "GravityResult": closed(&["ok", "translation_mm", "rotation_deg"],
            json!({ "ok": { "type": "boolean" }, "translation_mm": number, "rotation_deg": number })),
        "Validation": closed(
            &["valid", "reasons", "pen_mm", "spen_mm", "q1", "contact_fingers", "touches_part",
              "grasps_part", "caption", "pregrasp", "squeeze"],
            json!({ "valid": { "type": "boolean" }, "reasons": { "type": "array", "items": text },
                    "pen_mm": number, "spen_mm": number,
                    "gravity": { "type": "object", "additionalProperties": schema_ref("GravityResult") },
                    "q1": number,
                    "contact_fingers": { "type": "array", "items": { "enum": fingers() } },
                    "touches_part": { "type": "boolean" }, "grasps_part": { "type": "boolean" },
                    "caption": text, "pregrasp": by_name, "squeeze": by_name })),
        "Grasp": closed(
            &["id", "object_id", "batch_id", "schema", "object", "part", "style", "seed", "index",
              "hand", "wrist", "joints"],
            json!({ "id": { "type": "integer", "minimum": 1 }, "object_id": uuid, "batch_id": uuid,
                    "schema": { "type": "integer", "minimum": 1 }, "object": text, "part": text,
                    "style": text, "seed": count, "index": count, "hand": text,
                    "object_transform": schema_ref("ObjectTransform"),
                    "wrist": schema_ref("Wrist"), "joints": by_name, "energy": by_name,
                    "config_hash": text, "validation": schema_ref("Validation") })),
        "GraspPage": page("Grasp"),
        "BatchManifest": manifest_schema(),
        "Stats": closed(&["batch", "objects", "categories", "parts", "grasps", "styles"], json!({
            "batch": nullable(uuid.clone()), "objects": count, "categories": count, "parts": count,
            "grasps": count, "styles": { "type": "array", "items": style_row } })),
    })
}

/// The upload's `manifest` field (`rest::upload::BatchManifest`): what parses, with the ranges
/// `ManifestOptions::resolve` checks one field at a time; what needs more than one field or the
/// files (a split into more than 10 000 shards, a configuration out of range, a file the upload
/// does not carry) is the documented 400s and 422s. Every optional field may also be `null`.
fn manifest_schema() -> Value {
    let or_null = |t: &str| json!([t, "null"]);
    let count = json!({ "type": or_null("integer"), "minimum": 1, "maximum": u32::MAX });
    let text = json!({ "type": or_null("string") });
    let options = closed(
        &[],
        json!({
            "styles": { "type": or_null("array"), "minItems": 1,
                        "items": { "type": "string", "enum": styles() } },
            "inits_per_part": count, "shard_size": count, "max_attempts": count,
            "seed": { "type": or_null("integer"), "minimum": 0, "maximum": i64::MAX },
            "priority": { "type": or_null("integer"), "minimum": i32::MIN, "maximum": i32::MAX },
            "config": { "type": or_null("object") },
        }),
    );
    let object = closed(
        &["name", "mesh"],
        json!({
            "name": { "type": "string" }, "mesh": { "type": "string" },
            "category": text, "face_labels": text, "part_names": text,
            "real_size": { "type": or_null("number") }, "labels_checksum": text, "single_part": text,
        }),
    );
    closed(
        &["objects"],
        json!({ "name": { "type": "string" }, "options": options,
                "objects": { "type": "array", "items": object } }),
    )
}

/// `GET /openapi.json`: the document of this coordinator's configuration.
pub async fn serve(State(ctx): State<ApiContext>) -> Json<Value> {
    Json(document(ctx.config.reads_gated()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_link_leads_to_a_documented_operation_and_parameter() {
        let doc = document(false);
        let mut parameters: Map<String, Value> = Map::new();
        for item in doc["paths"].as_object().unwrap().values() {
            for operation in item.as_object().unwrap().values() {
                let names: Vec<Value> = operation["parameters"]
                    .as_array()
                    .unwrap()
                    .iter()
                    .map(|p| p["name"].clone())
                    .collect();
                parameters
                    .insert(operation["operationId"].as_str().unwrap().to_owned(), names.into());
            }
        }
        let mut links = 0;
        for item in doc["paths"].as_object().unwrap().values() {
            for operation in item.as_object().unwrap().values() {
                for response in operation["responses"].as_object().unwrap().values() {
                    for (name, link) in response["links"].as_object().into_iter().flatten() {
                        let target = link["operationId"].as_str().unwrap();
                        let accepted =
                            parameters.get(target).unwrap_or_else(|| panic!("{name}: {target}"));
                        for parameter in link["parameters"].as_object().unwrap().keys() {
                            assert!(
                                accepted.as_array().unwrap().contains(&json!(parameter)),
                                "{name}: {parameter}"
                            );
                        }
                        links += 1;
                    }
                }
            }
        }
        assert_eq!(links, LINKS.len(), "every link is attached to its operation");
    }

    #[test]
    fn reads_need_a_token_only_where_they_are_gated() {
        for gated in [false, true] {
            let doc = document(gated);
            let read = &doc["paths"]["/v1/grasps"]["get"];
            assert_eq!(read["responses"].get("401").is_some(), gated);
            assert_eq!(read.get("security").is_some(), gated);
            let write = &doc["paths"]["/v1/batches"]["post"];
            assert!(write["responses"]["401"].is_object() && write["responses"]["403"].is_object());
            assert!(doc["paths"]["/healthz"]["get"]["responses"].as_object().unwrap().len() == 1);
        }
        let parameter = |path: &str, name: &str| {
            document(false)["paths"][path]["get"]["parameters"]
                .as_array()
                .unwrap()
                .iter()
                .find(|p| p["name"] == name)
                .map(|p| p["schema"].clone())
                .unwrap()
        };
        assert_eq!(parameter("/v1/grasps/{id}", "id")["type"], "integer");
        assert_eq!(parameter("/v1/objects/{id}", "id")["format"], "uuid");
        assert_eq!(parameter("/v1/grasps", "style")["enum"], json!(["wrap", "pinch"]));
        assert_eq!(parameter("/v1/grasps", "finger")["items"]["enum"], json!(fingers()));
        assert_eq!(parameter("/v1/grasps", "limit")["minimum"], 1);
        assert_eq!(parameter("/v1/grasps", "valid")["type"], "boolean");
    }
}
