//! Settings of the REST API.

use std::time::Duration;

/// How the REST API authenticates and protects itself. Its `Debug` output shows whether each
/// token is set, never the token.
#[derive(Clone, PartialEq, Eq)]
pub struct RestConfig {
    /// Bearer token required for writes (batch upload, cancel, requeue). `None` disables writes.
    pub operator_token: Option<String>,
    /// Bearer token required for reads; `None` makes reads public. The operator token is
    /// accepted for reads too.
    pub read_token: Option<String>,
    /// Largest accepted batch upload (the whole multipart body), bytes; larger → 413.
    pub max_upload_bytes: usize,
    /// Largest accepted body on every other route, bytes.
    pub max_body_bytes: usize,
    /// Most objects in one batch upload.
    pub max_objects_per_batch: usize,
    /// Time limit for producing a response (headers); streamed exports are not cut by it.
    pub request_timeout: Duration,
    /// Requests served at once; beyond it requests get 503 with `Retry-After`.
    pub max_concurrent_requests: usize,
    /// Batch uploads received and parsed at once; beyond it uploads get 503 with `Retry-After`
    /// before their body is read. An upload holds up to `max_upload_bytes` in memory plus what
    /// parsing its meshes takes, so this bounds the coordinator's memory for uploads at about
    /// this many times that.
    pub max_concurrent_uploads: usize,
    /// Object meshes converted for download (`GET /v1/objects/{id}/mesh`) at once; further
    /// downloads wait their turn within `request_timeout`. A conversion parses the stored mesh
    /// (seconds and hundreds of MB for one of the loader's largest), so this bounds the CPU and
    /// memory downloads can take. A download keeps its place until its text is sent or its
    /// client goes; a conversion outlives a request that timed out and keeps its place until it
    /// ends.
    pub max_concurrent_mesh_conversions: usize,
    /// Connections open at once; further ones wait unaccepted until one closes
    /// (`rest::RestListener`). Each open connection can hold one response in memory.
    pub max_connections: usize,
    /// A connection whose client takes nothing of what is sent for this long is closed.
    pub send_timeout: Duration,
    /// Grasps fetched per database round trip while exporting.
    pub export_chunk: u32,
}

impl RestConfig {
    /// Whether reads need a token (a non-empty read token is set); otherwise they are public.
    pub fn reads_gated(&self) -> bool {
        self.read_token.as_ref().is_some_and(|t| !t.is_empty())
    }
}

impl Default for RestConfig {
    fn default() -> Self {
        Self {
            operator_token: None,
            read_token: None,
            max_upload_bytes: 256 * 1024 * 1024,
            max_body_bytes: 64 * 1024,
            max_objects_per_batch: 10_000,
            request_timeout: Duration::from_secs(60),
            max_concurrent_requests: 256,
            max_concurrent_uploads: 2,
            max_concurrent_mesh_conversions: 2,
            max_connections: 512,
            send_timeout: Duration::from_secs(60),
            export_chunk: 2_000,
        }
    }
}

impl std::fmt::Debug for RestConfig {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        use crate::config::redact;
        f.debug_struct("RestConfig")
            .field("operator_token", &redact(&self.operator_token))
            .field("read_token", &redact(&self.read_token))
            .field("max_upload_bytes", &self.max_upload_bytes)
            .field("max_body_bytes", &self.max_body_bytes)
            .field("max_objects_per_batch", &self.max_objects_per_batch)
            .field("request_timeout", &self.request_timeout)
            .field("max_concurrent_requests", &self.max_concurrent_requests)
            .field("max_concurrent_uploads", &self.max_concurrent_uploads)
            .field("max_concurrent_mesh_conversions", &self.max_concurrent_mesh_conversions)
            .field("max_connections", &self.max_connections)
            .field("send_timeout", &self.send_timeout)
            .field("export_chunk", &self.export_chunk)
            .finish()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn debug_output_never_shows_a_token() {
        let config = RestConfig {
            operator_token: Some("operator-secret".into()),
            read_token: Some("reader-secret".into()),
            ..RestConfig::default()
        };
        let text = format!("{config:?}");
        assert!(!text.contains("secret"), "{text}");
        assert!(text.contains("operator_token: Some(\"<redacted>\")"), "{text}");
    }
}
