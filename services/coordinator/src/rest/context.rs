//! What every handler reads: the database, the store, the REST settings, the draining flag and
//! the metrics.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

/// Answers whether the coordinator is draining.
pub type DrainingFlag = Arc<dyn Fn() -> bool + Send + Sync>;

use dexgrasp_store::{PgPool, Store};
use tokio::sync::Semaphore;

use super::config::RestConfig;
use super::metrics::RestMetrics;

/// Shared state of the REST handlers (cheap to clone).
#[derive(Clone)]
pub struct ApiContext {
    /// Read queries run on this pool.
    pub pool: PgPool,
    /// Writes (batch creation, cancel, requeue) go through the store.
    pub store: Arc<dyn Store>,
    /// Settings.
    pub config: Arc<RestConfig>,
    /// True once the coordinator drains: `/readyz` then answers 503.
    pub draining: DrainingFlag,
    /// The coordinator's metrics registry (served at `/metrics`).
    pub registry: prometheus::Registry,
    /// The REST API's own metrics (registered in `registry`).
    pub metrics: RestMetrics,
    /// Permits for concurrent requests.
    pub limiter: Arc<Semaphore>,
    /// Permits for concurrent batch uploads (`RestConfig::max_concurrent_uploads`).
    pub uploads: Arc<Semaphore>,
    /// Permits for concurrent mesh conversions (`RestConfig::max_concurrent_mesh_conversions`).
    pub mesh_conversions: Arc<Semaphore>,
}

impl ApiContext {
    /// A context whose draining flag is `draining`; registers the REST metrics in `registry`.
    pub fn new(
        pool: PgPool,
        store: Arc<dyn Store>,
        config: RestConfig,
        draining: Arc<AtomicBool>,
        registry: prometheus::Registry,
    ) -> Self {
        let flag: DrainingFlag = Arc::new(move || draining.load(Ordering::SeqCst));
        Self::with_draining(pool, store, config, flag, registry)
    }

    /// A context whose draining state is answered by `draining`.
    pub fn with_draining(
        pool: PgPool,
        store: Arc<dyn Store>,
        config: RestConfig,
        draining: DrainingFlag,
        registry: prometheus::Registry,
    ) -> Self {
        let metrics = RestMetrics::register(&registry);
        let limiter = Arc::new(Semaphore::new(config.max_concurrent_requests.max(1)));
        let uploads = Arc::new(Semaphore::new(config.max_concurrent_uploads.max(1)));
        let mesh_conversions =
            Arc::new(Semaphore::new(config.max_concurrent_mesh_conversions.max(1)));
        let config = Arc::new(config);
        Self {
            pool,
            store,
            config,
            draining,
            registry,
            metrics,
            limiter,
            uploads,
            mesh_conversions,
        }
    }

    /// Whether the coordinator is draining.
    pub fn is_draining(&self) -> bool {
        (self.draining)()
    }

    /// The context for the coordinator's [`AppState`](crate::AppState).
    pub fn from_app_state(state: &crate::AppState) -> Self {
        let config = RestConfig {
            operator_token: state.config.operator_token.clone(),
            read_token: state.config.read_token.clone(),
            ..RestConfig::default()
        };
        let app = state.clone();
        Self::with_draining(
            state.read_pool.clone(),
            state.store.clone(),
            config,
            Arc::new(move || app.is_draining()),
            state.metrics.registry.clone(),
        )
    }
}
