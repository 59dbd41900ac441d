//! Retry timing: exponential backoff with deterministic jitter.

use std::time::Duration;

use sha2::{Digest, Sha256};

use crate::JobId;

/// How failed jobs are spaced out.
///
/// The delay before retry `n` (the `n`-th failure, `n ≥ 1`) is
/// `min(max, base · 2^(n−1)) · (1 − jitter · u)` with `u ∈ [0, 1)` derived from
/// `(job id, attempt)` — the "equal/decorrelated jitter" family of the AWS Architecture Blog
/// post *Exponential Backoff And Jitter* (2015), made deterministic so that tests and replicas
/// agree on the schedule.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RetryPolicy {
    /// Delay after the first failure.
    pub base: Duration,
    /// Upper bound on any delay.
    pub max: Duration,
    /// Fraction of the delay that jitter may remove, in `[0, 1]`.
    pub jitter: f64,
}

impl Default for RetryPolicy {
    fn default() -> Self {
        Self { base: Duration::from_secs(2), max: Duration::from_secs(600), jitter: 0.5 }
    }
}

impl RetryPolicy {
    /// Delay before the retry that follows the `failures`-th failure of `job_id` at `attempt`.
    pub fn delay(&self, job_id: JobId, attempt: i32, failures: i32) -> Duration {
        let exponent = failures.saturating_sub(1).clamp(0, 62) as u32;
        let factor = 2f64.powi(exponent as i32);
        let raw = (self.base.as_secs_f64() * factor).min(self.max.as_secs_f64());
        let u = unit_hash(job_id, attempt);
        let jitter = self.jitter.clamp(0.0, 1.0);
        Duration::from_secs_f64(raw * (1.0 - jitter * u))
    }
}

/// A value in `[0, 1)` fixed by `(job_id, attempt)`: the top 53 bits of their SHA-256.
fn unit_hash(job_id: JobId, attempt: i32) -> f64 {
    let mut h = Sha256::new();
    h.update(job_id.to_le_bytes());
    h.update(attempt.to_le_bytes());
    let bytes: [u8; 32] = h.finalize().into();
    let mut first = [0u8; 8];
    first.copy_from_slice(&bytes[..8]);
    (u64::from_le_bytes(first) >> 11) as f64 / (1u64 << 53) as f64
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn delays_double_within_jitter_and_stop_at_the_cap() {
        let p =
            RetryPolicy { base: Duration::from_secs(1), max: Duration::from_secs(10), jitter: 0.5 };
        for (failures, nominal) in [(1, 1.0), (2, 2.0), (3, 4.0), (4, 8.0), (5, 10.0), (40, 10.0)] {
            let d = p.delay(17, failures + 1, failures).as_secs_f64();
            assert!(d <= nominal && d >= nominal * 0.5, "failures {failures}: {d} vs {nominal}");
        }
    }

    #[test]
    fn jitter_is_deterministic_and_spread() {
        let p = RetryPolicy::default();
        assert_eq!(p.delay(5, 2, 1), p.delay(5, 2, 1));
        let distinct: std::collections::BTreeSet<u128> =
            (0..50).map(|id| p.delay(id, 1, 1).as_nanos()).collect();
        assert!(distinct.len() > 45, "jitter collapses: {} distinct", distinct.len());
    }

    #[test]
    fn zero_jitter_gives_the_plain_exponential() {
        let p = RetryPolicy {
            base: Duration::from_millis(100),
            max: Duration::from_secs(60),
            jitter: 0.0,
        };
        assert_eq!(p.delay(1, 1, 3), Duration::from_millis(400));
    }
}
