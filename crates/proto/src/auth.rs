//! Bearer-token authentication for the worker protocol.
//!
//! Workers send `authorization: Bearer <token>` with every request ([`BearerToken`] as a client
//! interceptor); the coordinator checks it ([`RequireBearer`] as a server interceptor) and
//! answers anything else with `UNAUTHENTICATED`.

use tonic::metadata::MetadataValue;
use tonic::service::Interceptor;
use tonic::{Request, Status};

/// The metadata key carrying the token.
pub const AUTHORIZATION: &str = "authorization";

/// Client side: adds `authorization: Bearer <token>` to every request.
#[derive(Clone)]
pub struct BearerToken {
    header: MetadataValue<tonic::metadata::Ascii>,
}

/// Why a token cannot be used.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct InvalidToken;

impl std::fmt::Display for InvalidToken {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(
            "the worker token must be printable ASCII without spaces (hint: check DEXGRASP_WORKER_TOKEN)",
        )
    }
}

impl std::error::Error for InvalidToken {}

impl BearerToken {
    /// Wraps `token`; fails when it cannot travel in a metadata value.
    pub fn new(token: &str) -> Result<Self, InvalidToken> {
        if token.is_empty() || !token.bytes().all(|b| b.is_ascii_graphic()) {
            return Err(InvalidToken);
        }
        let header = format!("Bearer {token}").parse().map_err(|_| InvalidToken)?;
        Ok(Self { header })
    }
}

impl std::fmt::Debug for BearerToken {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        // Never print the secret.
        f.write_str("BearerToken(..)")
    }
}

impl Interceptor for BearerToken {
    fn call(&mut self, mut request: Request<()>) -> Result<Request<()>, Status> {
        request.metadata_mut().insert(AUTHORIZATION, self.header.clone());
        Ok(request)
    }
}

/// Server side: accepts a request only when it carries the expected bearer token.
#[derive(Clone)]
pub struct RequireBearer {
    expected: std::sync::Arc<[u8]>,
}

impl RequireBearer {
    /// Accepts requests carrying `token`.
    pub fn new(token: &str) -> Self {
        Self { expected: token.as_bytes().into() }
    }

    /// Whether the `authorization` value `header` carries the expected token.
    pub fn accepts(&self, header: Option<&str>) -> bool {
        let Some(presented) = header.and_then(|h| h.strip_prefix("Bearer ")) else {
            return false;
        };
        !self.expected.is_empty() && constant_time_eq(presented.as_bytes(), &self.expected)
    }
}

impl std::fmt::Debug for RequireBearer {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("RequireBearer(..)")
    }
}

impl Interceptor for RequireBearer {
    fn call(&mut self, request: Request<()>) -> Result<Request<()>, Status> {
        let header = request.metadata().get(AUTHORIZATION).and_then(|v| v.to_str().ok());
        if self.accepts(header) {
            Ok(request)
        } else {
            Err(Status::unauthenticated(
                "missing or wrong worker token (hint: pass the coordinator's token with --token)",
            ))
        }
    }
}

/// Compares two byte strings in time that depends only on their lengths, so the token cannot be
/// guessed byte by byte from response times.
fn constant_time_eq(a: &[u8], b: &[u8]) -> bool {
    if a.len() != b.len() {
        return false;
    }
    a.iter().zip(b).fold(0u8, |acc, (x, y)| acc | (x ^ y)) == 0
}

#[cfg(test)]
mod tests {
    use super::*;

    fn request_with(header: Option<&str>) -> Request<()> {
        let mut request = Request::new(());
        if let Some(h) = header {
            request.metadata_mut().insert(AUTHORIZATION, h.parse().unwrap());
        }
        request
    }

    #[test]
    fn right_token_passes_and_anything_else_is_unauthenticated() {
        let mut check = RequireBearer::new("s3cret");
        assert!(check.call(request_with(Some("Bearer s3cret"))).is_ok());
        for bad in [
            None,
            Some("Bearer s3cre"),
            Some("Bearer s3cret2"),
            Some("s3cret"),
            Some("Basic s3cret"),
        ] {
            let status = check.call(request_with(bad)).unwrap_err();
            assert_eq!(status.code(), tonic::Code::Unauthenticated, "{bad:?}");
        }
    }

    #[test]
    fn client_interceptor_produces_what_the_server_accepts() {
        let mut client = BearerToken::new("tok-123").unwrap();
        let request = client.call(Request::new(())).unwrap();
        let mut server = RequireBearer::new("tok-123");
        assert!(server.call(request).is_ok());
    }

    #[test]
    fn empty_expected_token_accepts_nothing() {
        let check = RequireBearer::new("");
        assert!(!check.accepts(Some("Bearer ")));
    }

    #[test]
    fn tokens_with_spaces_or_control_bytes_are_refused() {
        assert!(BearerToken::new("a b").is_err());
        assert!(BearerToken::new("").is_err());
        assert!(BearerToken::new("a\nb").is_err());
    }
}
