//! The gRPC client with the bearer token, and the retry rules.

use std::time::Duration;

use dexgrasp_proto::auth::BearerToken;
use dexgrasp_proto::v1::worker_service_client::WorkerServiceClient;
use tonic::service::interceptor::InterceptedService;
use tonic::transport::{Channel, Endpoint};
use tonic::{Code, Status};

use crate::{WorkerConfig, WorkerError};

/// The client every task clones (cheap: one shared HTTP/2 connection).
pub(crate) type Client = WorkerServiceClient<InterceptedService<Channel, BearerToken>>;

/// A lazily connecting client: a coordinator that is not up yet is not an error here.
pub(crate) fn client(config: &WorkerConfig) -> Result<Client, WorkerError> {
    let bad = |message: String| WorkerError::BadUrl { url: config.coordinator.clone(), message };
    let endpoint = Endpoint::from_shared(config.coordinator.clone())
        .map_err(|e| bad(e.to_string()))?
        .connect_timeout(Duration::from_secs(5))
        .timeout(Duration::from_secs(120))
        .tcp_nodelay(true)
        .http2_keep_alive_interval(Duration::from_secs(20))
        .keep_alive_while_idle(true);
    let token = BearerToken::new(&config.token)?;
    Ok(WorkerServiceClient::with_interceptor(endpoint.connect_lazy(), token)
        .max_decoding_message_size(dexgrasp_proto::MAX_MESSAGE_BYTES)
        .max_encoding_message_size(dexgrasp_proto::MAX_MESSAGE_BYTES))
}

/// Whether a failed call may succeed later (coordinator restarting, network hiccup, database
/// briefly away).
pub(crate) fn is_transient(status: &Status) -> bool {
    matches!(
        status.code(),
        Code::Unavailable
            | Code::Unknown
            | Code::Cancelled
            | Code::DeadlineExceeded
            | Code::ResourceExhausted
            | Code::Aborted
    )
}

/// Capped exponential backoff with full jitter ("Exponential Backoff And Jitter", AWS
/// Architecture Blog, 2015): the `n`-th consecutive failure waits a uniform time in
/// `[0, min(max, min_delay · 2^n)]`, at least `min_delay / 2`.
#[derive(Debug, Clone)]
pub(crate) struct Backoff {
    min: Duration,
    max: Duration,
    failures: u32,
    rng: u64,
}

impl Backoff {
    pub(crate) fn new(min: Duration, max: Duration) -> Self {
        // Seeded from the process id and the clock: jitter only has to differ between workers.
        let nanos = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map_or(0, |d| d.subsec_nanos());
        Self {
            min,
            max,
            failures: 0,
            rng: u64::from(std::process::id()) << 32 | u64::from(nanos) | 1,
        }
    }

    /// The delay before the next try.
    pub(crate) fn next_delay(&mut self) -> Duration {
        let cap = self.min.saturating_mul(1u32 << self.failures.min(16)).min(self.max);
        self.failures = self.failures.saturating_add(1);
        // xorshift64*: enough for jitter.
        self.rng ^= self.rng >> 12;
        self.rng ^= self.rng << 25;
        self.rng ^= self.rng >> 27;
        let u = (self.rng.wrapping_mul(0x2545_F491_4F6C_DD1D) >> 11) as f64 / (1u64 << 53) as f64;
        cap.mul_f64(u).max(self.min / 2)
    }

    /// Back to the first delay after a success.
    pub(crate) fn reset(&mut self) {
        self.failures = 0;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn backoff_stays_within_its_bounds_and_grows() {
        let (min, max) = (Duration::from_millis(100), Duration::from_secs(2));
        let mut b = Backoff::new(min, max);
        for n in 0..20u32 {
            let d = b.next_delay();
            let cap = min.saturating_mul(1 << n.min(16)).min(max);
            assert!(d >= min / 2 && d <= cap.max(min / 2), "try {n}: {d:?}");
        }
        b.reset();
        assert!(b.next_delay() <= min);
    }
}
