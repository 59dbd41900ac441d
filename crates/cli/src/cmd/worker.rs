//! `dexgrasp worker`: a stateless worker leasing jobs from a coordinator.
//!
//! The first SIGTERM/SIGINT stops leasing, lets running jobs finish within `--grace-seconds`,
//! releases the rest and exits; a second signal exits at once.

use std::time::Duration;

use anyhow::Context as _;
use dexgrasp_worker::{Shutdown, WorkerConfig};

/// Arguments of `dexgrasp worker`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// The coordinator's gRPC URL.
    #[arg(long, env = "DEXGRASP_COORDINATOR", default_value = "http://127.0.0.1:50051")]
    coordinator: String,
    /// Bearer token the coordinator expects.
    #[arg(long, env = "DEXGRASP_WORKER_TOKEN", hide_env_values = true)]
    token: String,
    /// Jobs run at once (default: the number of cores).
    #[arg(long, env = "DEXGRASP_CONCURRENCY")]
    concurrency: Option<usize>,
    /// Worker id in leases and logs (default: worker-<pid>).
    #[arg(long, env = "DEXGRASP_WORKER_ID")]
    worker_id: Option<String>,
    /// Job kinds to run, comma-separated: prepare_object, synthesize_part, validate_part, echo
    /// (default: all of them).
    #[arg(long, env = "DEXGRASP_KINDS", value_delimiter = ',')]
    kinds: Vec<String>,
    /// Time running jobs get to finish on shutdown before their leases are released, seconds.
    #[arg(long, env = "DEXGRASP_GRACE_SECONDS", default_value_t = 30.0)]
    grace_seconds: f64,
}

/// Runs the subcommand.
pub fn run(args: Args) -> anyhow::Result<()> {
    let mut config = WorkerConfig::new(args.coordinator, args.token);
    if let Some(n) = args.concurrency {
        anyhow::ensure!(n > 0, "--concurrency must be at least 1");
        config.concurrency = n;
    }
    if let Some(id) = args.worker_id {
        config.worker_id = id;
    }
    config.kinds = args.kinds;
    config.grace_period = Duration::try_from_secs_f64(args.grace_seconds)
        .ok()
        .context("--grace-seconds must be a non-negative number")?;
    let runtime = tokio::runtime::Runtime::new().context("cannot start the async runtime")?;
    let report = runtime.block_on(async move {
        let shutdown = Shutdown::new();
        let signals = shutdown.clone();
        tokio::spawn(async move {
            loop {
                dexgrasp_worker::wait_for_signal().await;
                signals.escalate();
            }
        });
        dexgrasp_worker::run(config, shutdown).await
    });
    // A forced stop may leave a job function running on a blocking thread: do not wait for it.
    runtime.shutdown_timeout(Duration::from_millis(100));
    let report = report?;
    tracing::info!(?report, "worker exited");
    Ok(())
}
