//! The coordinator's settings (the CLI fills them from flags and environment variables).

use std::net::SocketAddr;
use std::time::Duration;

/// Database sessions of one coordinator, per pool.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct PoolSizes {
    /// The job engine's pool: claims, heartbeats, completions (their commits wait on the
    /// database's WAL flushes, so more sessions than cores pay: no-op jobs over gRPC ran at
    /// 2 200–2 400/s with 12 sessions and 1 900/s with 3 on a 2-core host).
    pub engine: u32,
    /// The REST API's read pool (CPU-bound queries: sessions beyond the cores only queue for
    /// them; see [`PoolSizes::default_api`]).
    pub api: u32,
}

impl PoolSizes {
    /// The default engine pool.
    pub const DEFAULT_ENGINE: u32 = 8;

    /// The default API read pool: this host's cores + 1 (2–16). On a 2-core host running the
    /// database too, `GET /v1/grasps` at 64 clients had p99 17.6 ms with 3 sessions, 20–22 ms
    /// with 4 and 24–25 ms with 8 (`tests/tests/api_load.rs`).
    pub fn default_api() -> u32 {
        let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
        (cores + 1).clamp(2, 16) as u32
    }
}

impl Default for PoolSizes {
    fn default() -> Self {
        Self { engine: Self::DEFAULT_ENGINE, api: Self::default_api() }
    }
}

/// Everything the coordinator needs to know besides its database. Its `Debug` output shows
/// whether each token is set, never the token.
#[derive(Clone)]
pub struct CoordinatorConfig {
    /// REST API address (`DEXGRASP_LISTEN`); port 0 picks a free port.
    pub listen: SocketAddr,
    /// Worker gRPC address (`DEXGRASP_GRPC_LISTEN`); port 0 picks a free port.
    pub grpc_listen: SocketAddr,
    /// Bearer token workers must present.
    pub worker_token: String,
    /// Bearer token for operator REST routes (batch upload, cancel, requeue); `None` refuses them.
    pub operator_token: Option<String>,
    /// Bearer token for read routes; `None` makes reads public.
    pub read_token: Option<String>,
    /// How long a lease lasts without a heartbeat.
    pub lease_duration: Duration,
    /// How often workers are told to heartbeat (a third of the lease by default).
    pub heartbeat_interval: Duration,
    /// How often expired leases are looked for.
    pub rescue_interval: Duration,
    /// How often queue gauges are refreshed from the database.
    pub metrics_interval: Duration,
    /// How long shutdown waits for in-flight requests.
    pub drain_timeout: Duration,
    /// Most jobs one lease request may take.
    pub max_lease_batch: u32,
}

impl CoordinatorConfig {
    /// Defaults for a coordinator on the given addresses with the given worker token.
    pub fn new(
        listen: SocketAddr,
        grpc_listen: SocketAddr,
        worker_token: impl Into<String>,
    ) -> Self {
        let lease_duration = Duration::from_secs(60);
        Self {
            listen,
            grpc_listen,
            worker_token: worker_token.into(),
            operator_token: None,
            read_token: None,
            lease_duration,
            heartbeat_interval: lease_duration / 3,
            rescue_interval: Duration::from_secs(5),
            metrics_interval: Duration::from_secs(5),
            drain_timeout: Duration::from_secs(30),
            max_lease_batch: 256,
        }
    }

    /// Sets the lease duration and a heartbeat interval of a third of it.
    pub fn with_lease_duration(mut self, lease: Duration) -> Self {
        self.lease_duration = lease;
        self.heartbeat_interval = lease / 3;
        self
    }
}

/// What `Debug` prints in place of a secret.
pub(crate) const REDACTED: &str = "<redacted>";

/// A token as `Debug` may show it: whether it is set, not what it is.
pub(crate) fn redact(token: &Option<String>) -> Option<&'static str> {
    token.as_ref().map(|_| REDACTED)
}

impl std::fmt::Debug for CoordinatorConfig {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("CoordinatorConfig")
            .field("listen", &self.listen)
            .field("grpc_listen", &self.grpc_listen)
            .field("worker_token", &REDACTED)
            .field("operator_token", &redact(&self.operator_token))
            .field("read_token", &redact(&self.read_token))
            .field("lease_duration", &self.lease_duration)
            .field("heartbeat_interval", &self.heartbeat_interval)
            .field("rescue_interval", &self.rescue_interval)
            .field("metrics_interval", &self.metrics_interval)
            .field("drain_timeout", &self.drain_timeout)
            .field("max_lease_batch", &self.max_lease_batch)
            .finish()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn debug_output_never_shows_a_token() {
        let addr: SocketAddr = "127.0.0.1:0".parse().unwrap();
        let mut config = CoordinatorConfig::new(addr, addr, "worker-secret-1");
        config.operator_token = Some("operator-secret-2".into());
        config.read_token = Some("reader-secret-3".into());
        for text in [format!("{config:?}"), format!("{config:#?}")] {
            assert!(!text.contains("secret"), "{text}");
            assert!(text.contains("worker_token") && text.contains(REDACTED), "{text}");
            assert!(text.contains("lease_duration"), "{text}");
        }
        config.read_token = None;
        assert!(format!("{config:?}").contains("read_token: None"));
    }
}
