//! Starting, running and stopping the coordinator.

use std::net::SocketAddr;
use std::sync::Arc;

use dexgrasp_proto::auth::RequireBearer;
use dexgrasp_proto::v1::worker_service_server::WorkerServiceServer;
use dexgrasp_store::{PgStore, PgStoreConfig};
use tokio::sync::watch;
use tokio::task::JoinHandle;
use tonic::service::interceptor::InterceptedService;
use tonic_health::server::HealthReporter;
use tracing::{info, warn};

use crate::service::WorkerGrpc;
use crate::{loops, AppState, CoordinatorConfig, CoordinatorError, PoolSizes};

/// A running coordinator: its servers and loops run on the Tokio runtime that started it.
pub struct Coordinator {
    state: AppState,
    grpc_addr: SocketAddr,
    rest_addr: SocketAddr,
    health: HealthReporter,
    shutdown: watch::Sender<bool>,
    tasks: Vec<JoinHandle<Result<(), CoordinatorError>>>,
}

impl std::fmt::Debug for Coordinator {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Coordinator")
            .field("grpc_addr", &self.grpc_addr)
            .field("rest_addr", &self.rest_addr)
            .finish()
    }
}

impl Coordinator {
    /// Connects to `database_url` (two pools: `pools.engine` sessions for the job engine,
    /// `pools.api` for the REST API's reads), applies the migrations and starts.
    pub async fn connect(
        database_url: &str,
        pools: PoolSizes,
        store_config: PgStoreConfig,
        config: CoordinatorConfig,
    ) -> Result<Self, CoordinatorError> {
        let pool = dexgrasp_store::connect(database_url, pools.engine).await?;
        dexgrasp_store::migrate(&pool).await?;
        let reads = dexgrasp_store::connect_reads(database_url, pools.api).await?;
        let store = PgStore::new(pool.clone(), store_config);
        Self::start(AppState::new(Arc::new(store), pool, config).with_read_pool(reads)).await
    }

    /// Binds both ports and starts the gRPC server, the REST server and the background loops.
    pub async fn start(state: AppState) -> Result<Self, CoordinatorError> {
        let config = state.config.clone();
        let bind = |addr: SocketAddr| async move {
            tokio::net::TcpListener::bind(addr)
                .await
                .map_err(|error| CoordinatorError::Bind { addr, error })
        };
        let grpc_listener = bind(config.grpc_listen).await?;
        let rest_listener = bind(config.listen).await?;
        let local = |l: &tokio::net::TcpListener, addr| {
            l.local_addr().map_err(|error| CoordinatorError::Bind { addr, error })
        };
        let grpc_addr = local(&grpc_listener, config.grpc_listen)?;
        let rest_addr = local(&rest_listener, config.listen)?;
        let (shutdown, _) = watch::channel(false);

        let (health, health_service) = tonic_health::server::health_reporter();
        health.set_serving::<WorkerServiceServer<WorkerGrpc>>().await;
        let worker_service = WorkerServiceServer::new(WorkerGrpc::new(state.clone()))
            .max_decoding_message_size(dexgrasp_proto::MAX_MESSAGE_BYTES)
            .max_encoding_message_size(dexgrasp_proto::MAX_MESSAGE_BYTES);
        let worker_service =
            InterceptedService::new(worker_service, RequireBearer::new(&config.worker_token));
        let mut grpc_stop = shutdown.subscribe();
        let incoming =
            tonic::transport::server::TcpIncoming::from(grpc_listener).with_nodelay(Some(true));
        let grpc = tokio::spawn(async move {
            tonic::transport::Server::builder()
                .add_service(health_service)
                .add_service(worker_service)
                .serve_with_incoming_shutdown(incoming, async move {
                    let _ = grpc_stop.wait_for(|stop| *stop).await;
                })
                .await
                .map_err(|e| CoordinatorError::Serve(format!("gRPC: {e}")))
        });

        let mut rest_stop = shutdown.subscribe();
        let api = crate::rest::ApiContext::from_app_state(&state);
        let rest_listener = crate::rest::RestListener::new(rest_listener, &api.config);
        let router = crate::rest::router_with(api);
        let rest = tokio::spawn(async move {
            axum::serve(rest_listener, router)
                .with_graceful_shutdown(async move {
                    let _ = rest_stop.wait_for(|stop| *stop).await;
                })
                .await
                .map_err(|e| CoordinatorError::Serve(format!("REST: {e}")))
        });

        let rescue = tokio::spawn({
            let (state, stop) = (state.clone(), shutdown.subscribe());
            async move {
                loops::rescue(state, stop).await;
                Ok(())
            }
        });
        let metrics = tokio::spawn({
            let (state, stop) = (state.clone(), shutdown.subscribe());
            async move {
                loops::refresh_metrics(state, stop).await;
                Ok(())
            }
        });
        info!(%grpc_addr, %rest_addr, "coordinator started");
        Ok(Self {
            state,
            grpc_addr,
            rest_addr,
            health,
            shutdown,
            tasks: vec![grpc, rest, rescue, metrics],
        })
    }

    /// The shared state (store, config, metrics).
    pub fn state(&self) -> &AppState {
        &self.state
    }

    /// Where the workers' gRPC service listens.
    pub fn grpc_addr(&self) -> SocketAddr {
        self.grpc_addr
    }

    /// Where the REST API listens.
    pub fn rest_addr(&self) -> SocketAddr {
        self.rest_addr
    }

    /// Graceful shutdown: stop leasing and report not-serving, then stop the servers (in-flight
    /// requests finish) and the loops, waiting at most the drain timeout.
    pub async fn shutdown(self) -> Result<(), CoordinatorError> {
        info!("coordinator draining");
        self.state.start_draining();
        self.health.set_not_serving::<WorkerServiceServer<WorkerGrpc>>().await;
        self.health.set_service_status("", tonic_health::ServingStatus::NotServing).await;
        let _ = self.shutdown.send(true);
        let drain = self.state.config.drain_timeout;
        let mut first_error = None;
        let joined = tokio::time::timeout(drain, async {
            for task in self.tasks {
                match task.await {
                    Ok(Ok(())) => {}
                    Ok(Err(e)) => {
                        first_error.get_or_insert(e);
                    }
                    Err(e) => {
                        first_error.get_or_insert(CoordinatorError::Serve(e.to_string()));
                    }
                }
            }
        })
        .await;
        if joined.is_err() {
            warn!(
                seconds = drain.as_secs(),
                "drain timeout reached; exiting with requests in flight"
            );
        }
        info!("coordinator stopped");
        first_error.map_or(Ok(()), Err)
    }
}

/// Runs `coordinator` until SIGINT or SIGTERM, then shuts it down gracefully; a second signal
/// during the drain returns at once.
pub async fn serve_until_signal(coordinator: Coordinator) -> Result<(), CoordinatorError> {
    wait_for_signal().await;
    info!("signal received; draining (a second signal exits at once)");
    tokio::select! {
        result = coordinator.shutdown() => result,
        _ = wait_for_signal() => {
            warn!("second signal; exiting without finishing the drain");
            Ok(())
        }
    }
}

/// Completes on SIGINT or (on Unix) SIGTERM.
pub async fn wait_for_signal() {
    #[cfg(unix)]
    {
        use tokio::signal::unix::{signal, SignalKind};
        match signal(SignalKind::terminate()) {
            Ok(mut term) => {
                tokio::select! {
                    _ = tokio::signal::ctrl_c() => {}
                    _ = term.recv() => {}
                }
            }
            Err(_) => {
                let _ = tokio::signal::ctrl_c().await;
            }
        }
    }
    #[cfg(not(unix))]
    {
        let _ = tokio::signal::ctrl_c().await;
    }
}
