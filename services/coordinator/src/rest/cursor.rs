//! Opaque pagination cursors: hex of `<scope>:<key>`. The scope (a fingerprint of the listing
//! and its filters) ties a cursor to the query it was issued for, so a cursor replayed against
//! another query is refused (400) instead of silently skipping rows.

use super::error::ApiError;

/// FNV-1a, 64 bit: a stable fingerprint (not a security measure; cursors carry no secrets).
fn fnv1a(bytes: impl IntoIterator<Item = u8>, mut hash: u64) -> u64 {
    for b in bytes {
        hash ^= u64::from(b);
        hash = hash.wrapping_mul(0x0000_0100_0000_01b3);
    }
    hash
}

/// A short fingerprint of a listing and its filters, independent of parameter order.
pub fn scope(listing: &str, filters: &[(&str, String)]) -> String {
    let mut sorted: Vec<&(&str, String)> = filters.iter().collect();
    sorted.sort();
    let mut hash = fnv1a(listing.bytes(), 0xcbf2_9ce4_8422_2325);
    for (key, value) in sorted {
        hash = fnv1a([0u8].into_iter().chain(key.bytes()).chain([1u8]).chain(value.bytes()), hash);
    }
    format!("{hash:016x}")
}

/// Encodes `key` under `scope`.
pub fn encode(scope: &str, key: &str) -> String {
    format!("{scope}:{key}").bytes().map(|b| format!("{b:02x}")).collect()
}

/// Decodes a cursor issued by [`encode`] for the same `scope`.
pub fn decode(scope: &str, cursor: &str) -> Result<String, ApiError> {
    let invalid = || {
        ApiError::bad_request(
            "invalid cursor (hint: pass back `next_cursor` unchanged, with the same filters)",
        )
    };
    if cursor.len() % 2 != 0 || !cursor.is_ascii() {
        return Err(invalid());
    }
    let bytes = (0..cursor.len())
        .step_by(2)
        .map(|i| u8::from_str_radix(&cursor[i..i + 2], 16))
        .collect::<Result<Vec<u8>, _>>()
        .map_err(|_| invalid())?;
    let text = String::from_utf8(bytes).map_err(|_| invalid())?;
    let (got_scope, key) = text.split_once(':').ok_or_else(invalid)?;
    if got_scope != scope {
        return Err(invalid());
    }
    Ok(key.to_owned())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_trip_and_scope_mismatch() {
        let a = scope("grasps", &[("part", "handle".into())]);
        let b = scope("grasps", &[("part", "body".into())]);
        assert_ne!(a, b);
        let cursor = encode(&a, "42");
        assert_eq!(decode(&a, &cursor).unwrap(), "42");
        assert_eq!(decode(&b, &cursor).unwrap_err().status, 400);
        assert_eq!(decode(&a, "zz").unwrap_err().status, 400);
        assert_eq!(decode(&a, "abc").unwrap_err().status, 400);
    }

    #[test]
    fn scope_ignores_parameter_order() {
        let x = scope("g", &[("a", "1".into()), ("b", "2".into())]);
        let y = scope("g", &[("b", "2".into()), ("a", "1".into())]);
        assert_eq!(x, y);
    }
}
