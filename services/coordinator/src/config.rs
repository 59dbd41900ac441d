//! The coordinator's settings (the CLI fills them from flags and environment variables).

use std::net::SocketAddr;
use std::time::Duration;

/// Everything the coordinator needs to know besides its database.
#[derive(Debug, Clone)]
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
