//! End-to-end suites live in `tests/tests/*.rs`; this library holds their shared helpers.
