//! The worker's settings.

use std::time::Duration;

/// Settings of one worker process.
#[derive(Clone)]
pub struct WorkerConfig {
    /// The coordinator's gRPC URL, e.g. `http://127.0.0.1:50051`.
    pub coordinator: String,
    /// Bearer token the coordinator expects.
    pub token: String,
    /// Identifies this worker in leases and logs.
    pub worker_id: String,
    /// Jobs run at once (threads); at least 1.
    pub concurrency: usize,
    /// Job kinds to lease (wire names); empty means every kind this build runs.
    pub kinds: Vec<String>,
    /// How long a drain lets running jobs finish before releasing them.
    pub grace_period: Duration,
    /// First retry delay when the coordinator is unreachable.
    pub backoff_min: Duration,
    /// Largest retry delay.
    pub backoff_max: Duration,
    /// Wait between lease requests that found no work.
    pub idle_poll: Duration,
    /// Artifact cache size, bytes.
    pub cache_bytes: usize,
}

impl WorkerConfig {
    /// Defaults for a worker of `coordinator` with `token`: one job per core, 30 s grace.
    pub fn new(coordinator: impl Into<String>, token: impl Into<String>) -> Self {
        let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
        Self {
            coordinator: coordinator.into(),
            token: token.into(),
            worker_id: format!("worker-{}", std::process::id()),
            concurrency: cores,
            kinds: Vec::new(),
            grace_period: Duration::from_secs(30),
            backoff_min: Duration::from_millis(100),
            backoff_max: Duration::from_secs(10),
            idle_poll: Duration::from_millis(200),
            cache_bytes: 512 * 1024 * 1024,
        }
    }
}

impl std::fmt::Debug for WorkerConfig {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        // The token is a secret: never print it.
        f.debug_struct("WorkerConfig")
            .field("coordinator", &self.coordinator)
            .field("worker_id", &self.worker_id)
            .field("concurrency", &self.concurrency)
            .field("kinds", &self.kinds)
            .field("grace_period", &self.grace_period)
            .finish_non_exhaustive()
    }
}
