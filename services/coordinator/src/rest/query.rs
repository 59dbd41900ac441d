//! Query-string parsing shared by the list routes: repeated keys (`finger=thumb&finger=index`),
//! typed values with clear 400s, and refusal of unknown parameters (a typo must not silently
//! widen a selection).

use std::str::FromStr;

use super::error::ApiError;

/// The decoded `key=value` pairs of a query string, in order.
#[derive(Debug, Clone, Default)]
pub struct QueryPairs(pub Vec<(String, String)>);

impl QueryPairs {
    /// Parses `raw` (without the `?`), refusing keys not in `allowed`.
    pub fn parse(raw: Option<&str>, allowed: &[&str]) -> Result<Self, ApiError> {
        let uri: axum::http::Uri = format!("/?{}", raw.unwrap_or(""))
            .parse()
            .map_err(|_| ApiError::bad_request("malformed query string"))?;
        let axum::extract::Query(pairs) =
            axum::extract::Query::<Vec<(String, String)>>::try_from_uri(&uri)
                .map_err(|e| ApiError::bad_request(format!("malformed query string: {e}")))?;
        if let Some((key, _)) = pairs.iter().find(|(k, _)| !allowed.contains(&k.as_str())) {
            return Err(ApiError::bad_request(format!(
                "unknown query parameter `{key}` (hint: accepted are {})",
                allowed.join(", ")
            )));
        }
        // No stored name holds U+0000 (the database's text cannot), so such a value is a typo or
        // an attack, not a filter that matches nothing.
        if let Some((key, _)) = pairs.iter().find(|(_, v)| v.contains('\0')) {
            return Err(ApiError::bad_request(format!(
                "query parameter `{key}` contains a NUL character (%00)"
            )));
        }
        Ok(Self(pairs))
    }

    /// The last value of `key`, if given and not empty.
    pub fn get(&self, key: &str) -> Option<&str> {
        self.0
            .iter()
            .rev()
            .find(|(k, _)| k == key)
            .map(|(_, v)| v.as_str())
            .filter(|v| !v.is_empty())
    }

    /// Every value of `key`, with comma-separated lists split.
    pub fn all(&self, key: &str) -> Vec<String> {
        self.0
            .iter()
            .filter(|(k, _)| k == key)
            .flat_map(|(_, v)| v.split(','))
            .map(str::trim)
            .filter(|v| !v.is_empty())
            .map(str::to_owned)
            .collect()
    }

    /// `key` parsed as `T`; a value that does not parse is a 400 naming the parameter.
    pub fn parsed<T: FromStr>(&self, key: &str, what: &str) -> Result<Option<T>, ApiError> {
        match self.get(key) {
            None => Ok(None),
            Some(v) => v.parse().map(Some).map_err(|_| {
                ApiError::bad_request(format!("query parameter `{key}`: `{v}` is not {what}"))
            }),
        }
    }

    /// A finite `f64` parameter.
    pub fn finite(&self, key: &str) -> Result<Option<f64>, ApiError> {
        let value: Option<f64> = self.parsed(key, "a number")?;
        match value {
            Some(v) if !v.is_finite() => Err(ApiError::bad_request(format!(
                "query parameter `{key}` must be a finite number"
            ))),
            other => Ok(other),
        }
    }

    /// The pairs that select rows (everything but `cursor` and `limit`), for cursor scopes.
    pub fn selection(&self) -> Vec<(&str, String)> {
        self.0
            .iter()
            .filter(|(k, _)| k != "cursor" && k != "limit")
            .map(|(k, v)| (k.as_str(), v.clone()))
            .collect()
    }
}
