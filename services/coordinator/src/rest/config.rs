//! Settings of the REST API.

use std::time::Duration;

/// How the REST API authenticates and protects itself.
#[derive(Debug, Clone, PartialEq, Eq)]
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
    /// Grasps fetched per database round trip while exporting.
    pub export_chunk: u32,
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
            export_chunk: 2_000,
        }
    }
}
