//! Answers checked against the coordinator's own OpenAPI document
//! (`dexgrasp_coordinator::rest::openapi::document`, what `GET /openapi.json` serves): the
//! status must be one the operation lists, and a JSON body must match that status's schema
//! (JSON Schema 2020-12 with formats asserted, so a UUID or a timestamp that is not one fails).
//! An export's JSON Lines are checked line by line against the `Grasp` schema.

use std::collections::HashMap;
use std::sync::Mutex;

use serde_json::{json, Value};

/// The document and the validators compiled from it so far, by schema reference.
pub struct ApiSchema {
    doc: Value,
    validators: Mutex<HashMap<String, std::sync::Arc<jsonschema::Validator>>>,
}

impl Default for ApiSchema {
    fn default() -> Self {
        Self::new()
    }
}

impl ApiSchema {
    /// The document a coordinator with public reads serves.
    pub fn new() -> Self {
        Self::with_reads_gated(false)
    }

    /// The document a coordinator serves whose reads are public or, when `gated`, need a token.
    pub fn with_reads_gated(gated: bool) -> Self {
        Self {
            doc: dexgrasp_coordinator::rest::openapi::document(gated),
            validators: Mutex::new(HashMap::new()),
        }
    }

    /// The document itself.
    pub fn document(&self) -> &Value {
        &self.doc
    }

    /// The path template of the document that `path` (no query) is an instance of.
    pub fn template_of(&self, path: &str) -> Option<String> {
        let segments: Vec<&str> = path.split('/').collect();
        self.doc["paths"].as_object()?.keys().find_map(|template| {
            let parts: Vec<&str> = template.split('/').collect();
            let matches = parts.len() == segments.len()
                && parts.iter().zip(&segments).all(|(t, s)| {
                    (t.starts_with('{') && t.ends_with('}') && !s.is_empty()) || t == s
                });
            matches.then(|| template.clone())
        })
    }

    fn validator(&self, reference: &str) -> std::sync::Arc<jsonschema::Validator> {
        let mut cache = self.validators.lock().expect("validator cache");
        if let Some(v) = cache.get(reference) {
            return v.clone();
        }
        let schema = json!({ "$ref": reference, "components": self.doc["components"] });
        let validator = jsonschema::options()
            .with_draft(jsonschema::Draft::Draft202012)
            .should_validate_formats(true)
            .build(&schema)
            .unwrap_or_else(|e| panic!("the document's schema {reference} does not compile: {e}"));
        let validator = std::sync::Arc::new(validator);
        cache.insert(reference.to_owned(), validator.clone());
        validator
    }

    /// Panics unless `value` matches the component schema `name`.
    pub fn assert_matches(&self, name: &str, value: &Value, context: &str) {
        let validator = self.validator(&format!("#/components/schemas/{name}"));
        let errors: Vec<String> = validator
            .iter_errors(value)
            .take(5)
            .map(|e| format!("{e} at {}", e.instance_path()))
            .collect();
        assert!(
            errors.is_empty(),
            "{context}: the body does not match schema {name}: {errors:?}\nbody: {}",
            truncated(&value.to_string())
        );
    }

    /// Reads `response` whole after checking it ([`Self::check`]) as the answer to `method`.
    pub async fn read(&self, method: &str, response: reqwest::Response) -> (u16, Vec<u8>) {
        let status = response.status().as_u16();
        let url = response.url().to_string();
        let content_type = response
            .headers()
            .get(reqwest::header::CONTENT_TYPE)
            .and_then(|v| v.to_str().ok())
            .map(str::to_owned);
        let body = response.bytes().await.expect("the body").to_vec();
        self.check(method, &url, status, content_type.as_deref(), &body);
        (status, body)
    }

    /// Panics unless `status` is documented for `method url` and `body` matches its schema.
    /// `url` may be a whole URL or a path with a query string.
    pub fn check(
        &self,
        method: &str,
        url: &str,
        status: u16,
        content_type: Option<&str>,
        body: &[u8],
    ) {
        let path = path_of(url);
        let context = format!("{} {path} → {status}", method.to_uppercase());
        let Some(template) = self.template_of(path) else {
            // Not a route: the fallback's 404 (or the URI limit's 414), in the error shape.
            assert!(matches!(status, 404 | 414), "{context}: an unknown route answered {status}");
            self.assert_matches("Error", &json_of(body, &context), &context);
            return;
        };
        let method = method.to_lowercase();
        let Some(operation) = self.doc["paths"][&template].get(&method) else {
            // A method the route does not serve (`HEAD` is served wherever `GET` is).
            if method == "head" && self.doc["paths"][&template].get("get").is_some() {
                return;
            }
            assert_eq!(status, 405, "{context}: {method} is not an operation of {template}");
            self.assert_matches("Error", &json_of(body, &context), &context);
            return;
        };
        let Some(response) = operation["responses"].get(status.to_string()) else {
            panic!(
                "{context}: status {status} is not documented for {template} (documented: {:?})",
                operation["responses"].as_object().map(|r| r.keys().collect::<Vec<_>>())
            );
        };
        let content = response["content"].as_object().expect("documented content");
        let (media, spec) = content.iter().next().expect("one media type");
        if let Some(actual) = content_type {
            let actual = actual.split(';').next().unwrap_or("").trim();
            let expected =
                if media == "model/obj" || media == "text/plain" { "text/plain" } else { media };
            assert!(
                actual == media || actual == expected,
                "{context}: content type {actual}, documented {media}"
            );
        }
        let reference = spec["schema"]["$ref"].as_str();
        match (media.as_str(), reference) {
            ("application/json", Some(reference)) => {
                let value = json_of(body, &context);
                let name = reference.rsplit('/').next().unwrap_or(reference);
                self.assert_matches(name, &value, &context);
            }
            ("application/x-ndjson", _) => {
                let text = std::str::from_utf8(body).expect("export is UTF-8");
                for (i, line) in text.lines().enumerate() {
                    let value = json_of(line.as_bytes(), &format!("{context}, line {}", i + 1));
                    self.assert_matches("Grasp", &value, &format!("{context}, line {}", i + 1));
                }
            }
            _ => {}
        }
    }
}

fn path_of(url: &str) -> &str {
    let without_scheme = url.split_once("://").map_or(url, |(_, rest)| rest);
    let path = if url.contains("://") {
        without_scheme.find('/').map_or("/", |at| &without_scheme[at..])
    } else {
        without_scheme
    };
    path.split(['?', '#']).next().unwrap_or(path)
}

fn json_of(body: &[u8], context: &str) -> Value {
    serde_json::from_slice(body).unwrap_or_else(|e| {
        panic!(
            "{context}: the body is not JSON ({e}): {}",
            truncated(&String::from_utf8_lossy(body))
        )
    })
}

fn truncated(text: &str) -> String {
    if text.len() <= 2000 {
        return text.to_owned();
    }
    let mut end = 2000;
    while !text.is_char_boundary(end) {
        end -= 1;
    }
    format!("{}…", &text[..end])
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn paths_match_their_templates() {
        let schema = ApiSchema::new();
        assert_eq!(schema.template_of("/v1/grasps").as_deref(), Some("/v1/grasps"));
        assert_eq!(schema.template_of("/v1/grasps/17").as_deref(), Some("/v1/grasps/{id}"));
        assert_eq!(
            schema.template_of("/v1/objects/x/mesh").as_deref(),
            Some("/v1/objects/{id}/mesh")
        );
        assert_eq!(schema.template_of("/v1/grasps/"), None);
        assert_eq!(schema.template_of("/v1/nothing"), None);
        assert_eq!(path_of("http://127.0.0.1:80/v1/grasps?limit=7"), "/v1/grasps");
        assert_eq!(path_of("/v1/stats?batch=x"), "/v1/stats");
    }

    /// A manifest the document refuses is one the server refuses (it does not parse, or its
    /// options do not resolve), and the valid ones pass both.
    #[test]
    fn manifests_the_schema_refuses_the_server_refuses() {
        use dexgrasp_coordinator::rest::upload::BatchManifest;
        let schema = ApiSchema::new();
        let validator = schema.validator("#/components/schemas/BatchManifest");
        let server_accepts = |manifest: &Value| {
            serde_json::from_value::<BatchManifest>(manifest.clone())
                .is_ok_and(|m| m.options.resolve().is_ok())
        };
        let object = json!({"name": "mug", "mesh": "mug.obj"});
        let valid = [
            json!({"objects": [object]}),
            json!({"name": "b", "objects": [object, {"name": "cup", "mesh": "cup.glb",
                   "category": "cup", "face_labels": "l.json", "part_names": "p.json",
                   "real_size": 0.12, "labels_checksum": null, "single_part": null}]}),
            json!({"options": {"styles": ["wrap"], "inits_per_part": 64, "shard_size": 8,
                   "seed": 9223372036854775807u64, "priority": -3, "max_attempts": 2,
                   "config": {"synth": {"optim": {"iterations": 10}}}}, "objects": []}),
            json!({"options": {"styles": null, "seed": null, "config": null}, "objects": [object]}),
        ];
        for manifest in &valid {
            assert!(validator.is_valid(manifest), "the schema refuses {manifest}");
            assert!(server_accepts(manifest), "the server refuses {manifest}");
        }
        let invalid = [
            json!({}),
            json!({"objects": [object], "colour": "red"}),
            json!({"objects": [{"name": "mug"}]}),
            json!({"objects": [{"name": "mug", "mesh": "m.obj", "texture": "t.png"}]}),
            json!({"objects": [{"name": 3, "mesh": "m.obj"}]}),
            json!({"objects": {"name": "mug", "mesh": "m.obj"}}),
            json!({"name": null, "objects": []}),
            json!({"options": null, "objects": []}),
            json!({"options": {"styles": ["grip"]}, "objects": []}),
            json!({"options": {"seed": -1}, "objects": []}),
            json!({"options": {"seed": 1e20}, "objects": []}),
            json!({"options": {"seed": 9223372036854775808u64}, "objects": []}),
            json!({"options": {"styles": []}, "objects": []}),
            json!({"options": {"shard_size": 0}, "objects": []}),
            json!({"options": {"inits_per_part": 4294967296u64}, "objects": []}),
            json!({"options": {"priority": 2147483648u64}, "objects": []}),
            json!({"options": {"inits_per_part": 1.5}, "objects": []}),
            json!({"options": {"shards": 4}, "objects": []}),
            json!({"options": {"config": "fast"}, "objects": []}),
            json!({"objects": [{"name": "mug", "mesh": "m.obj", "real_size": "big"}]}),
        ];
        for manifest in &invalid {
            assert!(!validator.is_valid(manifest), "the schema accepts {manifest}");
            assert!(!server_accepts(manifest), "the server accepts {manifest}");
        }
    }

    #[test]
    fn bodies_that_break_the_schema_are_caught() {
        let schema = ApiSchema::new();
        let error = br#"{"error":{"code":"not_found","message":"no grasp 7"}}"#;
        schema.check("GET", "/v1/grasps/7", 404, Some("application/json"), error);
        for (status, body) in [
            // An undocumented status.
            (418, &error[..]),
            // An error without its message, with an unknown field, not JSON at all.
            (404, &br#"{"error":{"code":"not_found"}}"#[..]),
            (404, &br#"{"error":{"code":"x","message":"m","extra":1}}"#[..]),
            (404, &b"not found"[..]),
        ] {
            let caught = std::panic::catch_unwind(|| {
                schema.check("GET", "/v1/grasps/7", status, None, body);
            });
            assert!(caught.is_err(), "{status} {}", String::from_utf8_lossy(body));
        }
        // A page whose item has a malformed UUID, or misses its cursor.
        let page = json!({"items": [{"id": 1, "object_id": "not-a-uuid"}], "next_cursor": null});
        let caught = std::panic::catch_unwind(|| schema.assert_matches("GraspPage", &page, "page"));
        assert!(caught.is_err());
        let caught = std::panic::catch_unwind(|| {
            schema.assert_matches("GraspPage", &json!({"items": []}), "page")
        });
        assert!(caught.is_err());
        schema.assert_matches("GraspPage", &json!({"items": [], "next_cursor": null}), "page");
    }
}
