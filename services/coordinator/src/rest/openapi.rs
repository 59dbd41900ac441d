//! `GET /openapi.json`: the API described as an OpenAPI 3.1 document, built by hand from
//! [`OPERATIONS`]. The end-to-end tests check that every route the router serves is listed
//! here and that every listed operation is served.

use axum::Json;
use serde_json::{json, Map, Value};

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

/// One documented operation.
#[derive(Debug, Clone, Copy)]
pub struct Operation {
    /// HTTP method, lowercase.
    pub method: &'static str,
    /// Path template (`{id}` parameters).
    pub path: &'static str,
    /// One-line summary.
    pub summary: &'static str,
    /// Query parameters (name, description).
    pub query: &'static [(&'static str, &'static str)],
    /// Response media type on success.
    pub produces: &'static str,
    /// Success status.
    pub success: u16,
    /// Authentication.
    pub auth: Auth,
}

const PAGE: [(&str, &str); 2] = [
    ("limit", "page size (default 100, at most 1000)"),
    ("cursor", "opaque `next_cursor` of the previous page, with the same filters"),
];

const GRASP_FILTERS: [(&str, &str); 9] = [
    ("object", "object id"),
    ("batch", "batch id"),
    ("category", "object category"),
    ("part", "part name"),
    ("style", "`wrap` or `pinch`"),
    (
        "finger",
        "a contacting finger (`thumb`, `index`, `middle`, `ring`, `little` or `palm`); repeat (or \
         comma-separate) to require several",
    ),
    ("min_q1", "minimum Ferrari–Canny ε"),
    ("max_pen_mm", "maximum penetration depth, mm"),
    ("valid", "`true` or `false`"),
];

const GRASP_LIST: [(&str, &str); 11] = [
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

const OBJECT_LIST: [(&str, &str); 4] =
    [("batch", "batch id"), ("category", "object category"), PAGE[0], PAGE[1]];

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
        auth: Auth::Operator,
    },
    Operation {
        method: "get",
        path: "/v1/batches",
        summary: "List batches in creation order",
        query: &PAGE,
        produces: JSON,
        success: 200,
        auth: Auth::Read,
    },
    Operation {
        method: "get",
        path: "/v1/batches/{id}",
        summary: "A batch's progress: objects and jobs by state, grasps, failures",
        query: &[],
        produces: JSON,
        success: 200,
        auth: Auth::Read,
    },
    Operation {
        method: "post",
        path: "/v1/batches/{id}/cancel",
        summary: "Cancel a batch",
        query: &[],
        produces: JSON,
        success: 200,
        auth: Auth::Operator,
    },
    Operation {
        method: "post",
        path: "/v1/batches/{id}/requeue",
        summary: "Requeue a batch's dead jobs",
        query: &[],
        produces: JSON,
        success: 200,
        auth: Auth::Operator,
    },
    Operation {
        method: "get",
        path: "/v1/objects",
        summary: "List objects",
        query: &OBJECT_LIST,
        produces: JSON,
        success: 200,
        auth: Auth::Read,
    },
    Operation {
        method: "get",
        path: "/v1/objects/{id}",
        summary: "An object: transform, parts with OBB and category, summary",
        query: &[],
        produces: JSON,
        success: 200,
        auth: Auth::Read,
    },
    Operation {
        method: "get",
        path: "/v1/objects/{id}/mesh",
        summary: "The object's normalised mesh (Wavefront OBJ)",
        query: &[],
        produces: "model/obj",
        success: 200,
        auth: Auth::Read,
    },
    Operation {
        method: "get",
        path: "/v1/grasps",
        summary: "Query grasps (keyset pages)",
        query: &GRASP_LIST,
        produces: JSON,
        success: 200,
        auth: Auth::Read,
    },
    Operation {
        method: "get",
        path: "/v1/grasps/{id}",
        summary: "One grasp",
        query: &[],
        produces: JSON,
        success: 200,
        auth: Auth::Read,
    },
    Operation {
        method: "get",
        path: "/v1/stats",
        summary: "The dataset table (whole dataset or `batch`)",
        query: &[("batch", "batch id")],
        produces: JSON,
        success: 200,
        auth: Auth::Read,
    },
    Operation {
        method: "get",
        path: "/v1/export",
        summary: "Export a selection as JSON Lines (streamed)",
        query: &GRASP_FILTERS,
        produces: "application/x-ndjson",
        success: 200,
        auth: Auth::Read,
    },
    Operation {
        method: "get",
        path: "/healthz",
        summary: "Liveness",
        query: &[],
        produces: JSON,
        success: 200,
        auth: Auth::None,
    },
    Operation {
        method: "get",
        path: "/readyz",
        summary: "Readiness: database, migrations, not draining",
        query: &[],
        produces: JSON,
        success: 200,
        auth: Auth::None,
    },
    Operation {
        method: "get",
        path: "/metrics",
        summary: "Prometheus metrics",
        query: &[],
        produces: "text/plain",
        success: 200,
        auth: Auth::None,
    },
    Operation {
        method: "get",
        path: "/openapi.json",
        summary: "This document",
        query: &[],
        produces: JSON,
        success: 200,
        auth: Auth::None,
    },
];

fn error_response(description: &str) -> Value {
    json!({ "description": description, "content": { JSON: { "schema": { "$ref": "#/components/schemas/Error" } } } })
}

/// The OpenAPI document.
pub fn document() -> Value {
    let mut paths = Map::new();
    for op in OPERATIONS {
        let mut parameters: Vec<Value> = Vec::new();
        if op.path.contains("{id}") {
            parameters.push(json!({ "name": "id", "in": "path", "required": true, "schema": { "type": "string" } }));
        }
        for (name, description) in op.query {
            parameters.push(json!({ "name": name, "in": "query", "required": false, "description": description, "schema": { "type": "string" } }));
        }
        let mut responses = Map::new();
        responses.insert(
            op.success.to_string(),
            json!({ "description": "success", "content": { op.produces: {} } }),
        );
        responses.insert("400".into(), error_response("bad input"));
        if op.auth != Auth::None {
            responses.insert("401".into(), error_response("missing or wrong token"));
            responses.insert("403".into(), error_response("token not allowed here"));
        }
        if op.path.contains("{id}") {
            responses.insert("404".into(), error_response("unknown id"));
        }
        if op.method == "post" {
            responses.insert("409".into(), error_response("conflicts with the current state"));
        }
        if op.path == "/v1/batches" && op.method == "post" {
            responses.insert("413".into(), error_response("body over the upload limit"));
            responses.insert(
                "422".into(),
                error_response("some objects cannot be used; nothing stored"),
            );
        }
        responses
            .insert("503".into(), error_response("overloaded or unavailable; see Retry-After"));
        let mut operation = json!({
            "summary": op.summary,
            "operationId": format!("{}{}", op.method, op.path.replace(['/', '{', '}', '.'], "_")),
            "parameters": parameters,
            "responses": responses,
        });
        if op.auth != Auth::None {
            operation["security"] = json!([{ "bearer": [] }]);
        }
        if op.method == "post" && op.path == "/v1/batches" {
            operation["requestBody"] = json!({ "required": true, "content": { "multipart/form-data": {
                "schema": { "type": "object", "properties": {
                    "manifest": { "type": "string", "description": "the batch manifest (JSON), see docs/api.md" },
                    "file": { "type": "array", "items": { "type": "string", "format": "binary" } } } } } } });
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
            "schemas": { "Error": { "type": "object", "required": ["error"], "properties": { "error": {
                "type": "object", "required": ["code", "message"], "properties": {
                    "code": { "type": "string" }, "message": { "type": "string" },
                    "details": { "type": "array", "items": { "type": "object", "properties": {
                        "object": { "type": "string" }, "error": { "type": "string" } } } } } } } } }
        }
    })
}

/// `GET /openapi.json`.
pub async fn serve() -> Json<Value> {
    Json(document())
}
