//! `dexgrasp coordinator`: the scheduler, the workers' gRPC service and the REST API.
//!
//! Every flag has an environment fallback (`DEXGRASP_…`). Once both ports are bound it prints
//! one JSON line on stdout, `{"grpc": "HOST:PORT", "rest": "HOST:PORT"}` (useful with port 0).
//! SIGTERM/SIGINT drains gracefully; a second signal exits at once.

use std::net::SocketAddr;
use std::time::Duration;

use anyhow::Context as _;
use dexgrasp_coordinator::{Coordinator, CoordinatorConfig, PoolSizes};
use dexgrasp_store::{GraspCommit, PgStoreConfig, RecordStorage, RetryPolicy};

/// Arguments of `dexgrasp coordinator`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// PostgreSQL URL; migrations are applied at start.
    #[arg(long, env = "DEXGRASP_DATABASE_URL")]
    database_url: String,
    /// REST API address.
    #[arg(long, env = "DEXGRASP_LISTEN", default_value = "0.0.0.0:8080")]
    listen: SocketAddr,
    /// Worker gRPC address.
    #[arg(long, env = "DEXGRASP_GRPC_LISTEN", default_value = "0.0.0.0:50051")]
    grpc_listen: SocketAddr,
    /// Bearer token workers must present.
    #[arg(long, env = "DEXGRASP_WORKER_TOKEN", hide_env_values = true)]
    worker_token: String,
    /// Bearer token for operator REST routes (batch upload, cancel, requeue).
    #[arg(long, env = "DEXGRASP_OPERATOR_TOKEN", hide_env_values = true)]
    operator_token: Option<String>,
    /// Bearer token for read routes; empty or absent makes reads public.
    #[arg(long, env = "DEXGRASP_READ_TOKEN", hide_env_values = true)]
    read_token: Option<String>,
    /// Lease duration, seconds (workers heartbeat every third of it).
    #[arg(long, env = "DEXGRASP_LEASE_SECONDS", default_value_t = 60.0)]
    lease_seconds: f64,
    /// How often expired leases are rescued, seconds.
    #[arg(long, env = "DEXGRASP_RESCUE_INTERVAL_SECONDS", default_value_t = 5.0)]
    rescue_interval_seconds: f64,
    /// Delay before the first retry of a failed job, seconds (doubles per failure, with jitter).
    #[arg(long, env = "DEXGRASP_RETRY_BASE_SECONDS", default_value_t = 2.0)]
    retry_base_seconds: f64,
    /// How long a graceful shutdown waits for in-flight requests, seconds.
    #[arg(long, env = "DEXGRASP_DRAIN_TIMEOUT_SECONDS", default_value_t = 30.0)]
    drain_timeout_seconds: f64,
    /// Database sessions of this coordinator's job engine (claims, heartbeats, completions;
    /// docs/operations.md).
    #[arg(long, env = "DEXGRASP_DATABASE_CONNECTIONS", default_value_t = PoolSizes::DEFAULT_ENGINE)]
    database_connections: u32,
    /// Database sessions of the REST API's reads, a pool of their own [default: this host's
    /// cores + 1].
    #[arg(long, env = "DEXGRASP_API_DATABASE_CONNECTIONS")]
    api_database_connections: Option<u32>,
    /// How new grasp records are stored: `packed` (a third of the disk, faster ingestion) or
    /// `text` (their JSON, cheaper to serve); rows of either kind are read alike
    /// (docs/operations.md).
    #[arg(long, env = "DEXGRASP_GRASP_RECORDS", value_enum, default_value_t = GraspRecords::Packed)]
    grasp_records: GraspRecords,
    /// How completions that store grasps commit: `async` (without waiting for the WAL flush; a
    /// database crash can undo the last ~0.6 s of completions, whose jobs are then redone with
    /// the same results) or `sync` (docs/operations.md).
    #[arg(long, env = "DEXGRASP_GRASP_COMMIT", value_enum, default_value_t = GraspCommitArg::Async)]
    grasp_commit: GraspCommitArg,
}

/// Values of `--grasp-commit`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
enum GraspCommitArg {
    Async,
    Sync,
}

/// Values of `--grasp-records`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
enum GraspRecords {
    Packed,
    Text,
}

fn seconds(name: &str, value: f64) -> anyhow::Result<Duration> {
    Duration::try_from_secs_f64(value)
        .ok()
        .filter(|d| !d.is_zero())
        .with_context(|| format!("--{name} must be a positive number of seconds, not {value}"))
}

/// Runs the subcommand.
pub fn run(args: Args) -> anyhow::Result<()> {
    let mut config = CoordinatorConfig::new(args.listen, args.grpc_listen, args.worker_token)
        .with_lease_duration(seconds("lease-seconds", args.lease_seconds)?);
    anyhow::ensure!(
        !config.worker_token.is_empty(),
        "the worker token is empty (hint: set DEXGRASP_WORKER_TOKEN)"
    );
    config.operator_token = args.operator_token.filter(|t| !t.is_empty());
    config.read_token = args.read_token.filter(|t| !t.is_empty());
    config.rescue_interval = seconds("rescue-interval-seconds", args.rescue_interval_seconds)?;
    config.metrics_interval = config.rescue_interval;
    config.drain_timeout = seconds("drain-timeout-seconds", args.drain_timeout_seconds)?;
    let store_config = PgStoreConfig {
        retry: RetryPolicy {
            base: seconds("retry-base-seconds", args.retry_base_seconds)?,
            ..RetryPolicy::default()
        },
        records: match args.grasp_records {
            GraspRecords::Packed => RecordStorage::Packed,
            GraspRecords::Text => RecordStorage::Text,
        },
        grasp_commit: match args.grasp_commit {
            GraspCommitArg::Async => GraspCommit::Asynchronous,
            GraspCommitArg::Sync => GraspCommit::Synchronous,
        },
        ..PgStoreConfig::default()
    };
    let runtime = tokio::runtime::Runtime::new().context("cannot start the async runtime")?;
    runtime.block_on(async move {
        let pools = PoolSizes {
            engine: args.database_connections,
            api: args.api_database_connections.unwrap_or_else(PoolSizes::default_api),
        };
        let coordinator = Coordinator::connect(&args.database_url, pools, store_config, config)
            .await
            .context("cannot start the coordinator")?;
        println!(
            "{}",
            serde_json::json!({"grpc": coordinator.grpc_addr().to_string(), "rest": coordinator.rest_addr().to_string()})
        );
        dexgrasp_coordinator::serve_until_signal(coordinator).await?;
        anyhow::Ok(())
    })?;
    runtime.shutdown_timeout(Duration::from_millis(500));
    Ok(())
}
