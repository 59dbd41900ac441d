//! Bearer-token checks: operator token for writes, optional read token for reads.

use axum::http::{header, HeaderMap, StatusCode};

use super::config::RestConfig;
use super::error::ApiError;

/// What a route needs.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Access {
    /// Reads: public unless a read token is configured.
    Read,
    /// Writes: the operator token.
    Operator,
}

fn bearer(headers: &HeaderMap) -> Option<&str> {
    let value = headers.get(header::AUTHORIZATION)?.to_str().ok()?;
    let (scheme, token) = value.split_once(' ')?;
    scheme.eq_ignore_ascii_case("bearer").then_some(token.trim())
}

/// Compares in time independent of where the strings differ.
fn same(a: &str, b: &str) -> bool {
    a.len() == b.len() && a.bytes().zip(b.bytes()).fold(0u8, |acc, (x, y)| acc | (x ^ y)) == 0
}

/// Checks `headers` for `access`: 401 when the token is missing or wrong, 403 when writes are
/// disabled or a read token is used to write.
pub fn check(config: &RestConfig, headers: &HeaderMap, access: Access) -> Result<(), ApiError> {
    let given = bearer(headers);
    let is = |token: &Option<String>| match (token, given) {
        (Some(expected), Some(given)) => !expected.is_empty() && same(expected, given),
        _ => false,
    };
    match access {
        Access::Read => {
            if !config.reads_gated() || is(&config.read_token) || is(&config.operator_token) {
                return Ok(());
            }
            Err(unauthorized(given.is_some(), "a read token"))
        }
        Access::Operator => {
            if is(&config.operator_token) {
                return Ok(());
            }
            if config.operator_token.as_ref().is_none_or(|t| t.is_empty()) {
                return Err(ApiError::new(
                    StatusCode::FORBIDDEN,
                    "forbidden",
                    "writes are disabled on this server (hint: start the coordinator with an \
                     operator token)",
                ));
            }
            if is(&config.read_token) {
                return Err(ApiError::new(
                    StatusCode::FORBIDDEN,
                    "forbidden",
                    "the read token cannot write (hint: use the operator token)",
                ));
            }
            Err(unauthorized(given.is_some(), "the operator token"))
        }
    }
}

fn unauthorized(had_token: bool, what: &str) -> ApiError {
    let message = if had_token {
        format!("invalid bearer token (hint: this route needs {what})")
    } else {
        format!("missing bearer token (hint: send `Authorization: Bearer …` with {what})")
    };
    ApiError::new(StatusCode::UNAUTHORIZED, "unauthorized", message)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn headers(token: Option<&str>) -> HeaderMap {
        let mut h = HeaderMap::new();
        if let Some(t) = token {
            h.insert(header::AUTHORIZATION, format!("Bearer {t}").parse().unwrap());
        }
        h
    }

    fn config(read: Option<&str>) -> RestConfig {
        RestConfig {
            operator_token: Some("op".into()),
            read_token: read.map(str::to_owned),
            ..RestConfig::default()
        }
    }

    #[test]
    fn writes_need_the_operator_token() {
        let c = config(Some("rd"));
        assert!(check(&c, &headers(Some("op")), Access::Operator).is_ok());
        assert_eq!(check(&c, &headers(None), Access::Operator).unwrap_err().status, 401);
        assert_eq!(check(&c, &headers(Some("nope")), Access::Operator).unwrap_err().status, 401);
        assert_eq!(check(&c, &headers(Some("rd")), Access::Operator).unwrap_err().status, 403);
        let disabled = RestConfig::default();
        assert_eq!(
            check(&disabled, &headers(Some("op")), Access::Operator).unwrap_err().status,
            403
        );
    }

    #[test]
    fn reads_are_public_unless_gated() {
        assert!(check(&config(None), &headers(None), Access::Read).is_ok());
        let gated = config(Some("rd"));
        assert_eq!(check(&gated, &headers(None), Access::Read).unwrap_err().status, 401);
        assert!(check(&gated, &headers(Some("rd")), Access::Read).is_ok());
        assert!(check(&gated, &headers(Some("op")), Access::Read).is_ok());
    }
}
