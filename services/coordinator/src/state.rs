//! The state every handler shares.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

use dexgrasp_store::{PgPool, Store};

use crate::leases::LeaseCache;
use crate::metrics::Metrics;

/// Leases the coordinator remembers at most (each holds its job's payload, a few kB at most).
const LEASE_CACHE_CAPACITY: usize = 100_000;
use crate::CoordinatorConfig;

/// Shared by the gRPC service, the REST router and the background loops. Cheap to clone.
#[derive(Clone)]
pub struct AppState {
    /// The job queue and results.
    pub store: Arc<dyn Store>,
    /// The database pool, for read models outside the [`Store`] trait.
    pub pool: PgPool,
    /// The REST API's read queries run here: by default `pool`; a pool of its own (see
    /// [`AppState::with_read_pool`]) keeps dataset reads and job traffic from queueing behind
    /// each other.
    pub read_pool: PgPool,
    /// Settings.
    pub config: Arc<CoordinatorConfig>,
    /// Prometheus metrics (render with [`Metrics::render`]).
    pub metrics: Arc<Metrics>,
    /// Leases granted here, with their jobs' kind and payload (spares a read per report).
    pub leases: Arc<LeaseCache>,
    draining: Arc<AtomicBool>,
}

impl AppState {
    /// State over `store` (whose database is `pool`).
    pub fn new(store: Arc<dyn Store>, pool: PgPool, config: CoordinatorConfig) -> Self {
        Self {
            store,
            read_pool: pool.clone(),
            pool,
            config: Arc::new(config),
            metrics: Arc::new(Metrics::new()),
            leases: Arc::new(LeaseCache::new(LEASE_CACHE_CAPACITY)),
            draining: Arc::new(AtomicBool::new(false)),
        }
    }

    /// The same state with the REST API's reads on `read_pool`.
    pub fn with_read_pool(mut self, read_pool: PgPool) -> Self {
        self.read_pool = read_pool;
        self
    }

    /// Whether shutdown has begun: no new leases, `/readyz` and gRPC health report not ready.
    pub fn is_draining(&self) -> bool {
        self.draining.load(Ordering::SeqCst)
    }

    /// Marks the coordinator as draining.
    pub fn start_draining(&self) {
        self.draining.store(true, Ordering::SeqCst);
    }
}

impl std::fmt::Debug for AppState {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("AppState")
            .field("config", &self.config)
            .field("draining", &self.is_draining())
            .finish()
    }
}
