//! Query-string parsing shared by the list routes: repeated keys (`finger=thumb&finger=index`),
//! typed values with clear 400s, and refusal of unknown parameters (a typo must not silently
//! widen a selection). For the same reason an empty value (`object=`, as a script with an unset
//! variable sends) and a single-valued parameter given twice (`style=wrap&style=pinch`) are 400s
//! rather than "no filter" or "the last one wins".

use std::str::FromStr;

use super::error::ApiError;

/// The parameters that may be given more than once (each value adds a condition).
pub const REPEATABLE: [&str; 1] = ["finger"];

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
        if let Some((key, _)) = pairs.iter().find(|(_, v)| v.trim().is_empty()) {
            return Err(ApiError::bad_request(format!(
                "query parameter `{key}` is empty (hint: leave it out to select everything)"
            )));
        }
        for (at, (key, _)) in pairs.iter().enumerate() {
            if !REPEATABLE.contains(&key.as_str()) && pairs[..at].iter().any(|(k, _)| k == key) {
                return Err(ApiError::bad_request(format!(
                    "query parameter `{key}` is given more than once (hint: only {} repeat)",
                    REPEATABLE.map(|k| format!("`{k}`")).join(", ")
                )));
            }
        }
        Ok(Self(pairs))
    }

    /// The value of `key`, if given.
    pub fn get(&self, key: &str) -> Option<&str> {
        self.0.iter().find(|(k, _)| k == key).map(|(_, v)| v.as_str())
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

#[cfg(test)]
mod tests {
    use super::*;

    const ALLOWED: [&str; 4] = ["style", "finger", "limit", "cursor"];

    fn refusal(raw: &str) -> String {
        QueryPairs::parse(Some(raw), &ALLOWED).expect_err(raw).message
    }

    #[test]
    fn empty_repeated_and_unknown_parameters_are_refused_naming_them() {
        let query =
            QueryPairs::parse(Some("style=wrap&finger=thumb&finger=index,middle"), &ALLOWED)
                .expect("a valid query");
        assert_eq!(query.get("style"), Some("wrap"));
        assert_eq!(query.get("limit"), None);
        assert_eq!(query.all("finger"), ["thumb", "index", "middle"]);
        assert!(QueryPairs::parse(None, &ALLOWED).expect("no query").0.is_empty());

        for (raw, says) in [
            ("style=", "`style` is empty"),
            ("style=%20", "`style` is empty"),
            ("finger=thumb&finger=", "`finger` is empty"),
            ("style=wrap&style=pinch", "`style` is given more than once"),
            ("limit=5&style=wrap&limit=6", "`limit` is given more than once"),
            ("colour=red", "unknown query parameter `colour`"),
            ("style=a%00b", "NUL"),
        ] {
            let message = refusal(raw);
            assert!(message.contains(says), "{raw}: {message}");
        }
    }
}
