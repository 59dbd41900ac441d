//! Background loops: lease rescue and metrics refresh. Each runs until the shutdown signal and
//! survives database errors (logged, retried at the next tick).

use std::time::Duration;

use tokio::sync::watch;
use tracing::{info, warn};

use crate::AppState;

/// Most expired leases one rescue pass handles.
const RESCUE_BATCH: u32 = 1000;

/// Waits `period` or until shutdown; returns `false` on shutdown.
async fn tick(period: Duration, shutdown: &mut watch::Receiver<bool>) -> bool {
    if *shutdown.borrow() {
        return false;
    }
    tokio::select! {
        _ = tokio::time::sleep(period) => true,
        _ = shutdown.changed() => false,
    }
}

/// Rescues expired leases every `rescue_interval`: the store sends each such job back to
/// `available` with backoff (counted as a failure) or to `dead`. Safe with several replicas.
pub async fn rescue(state: AppState, mut shutdown: watch::Receiver<bool>) {
    while tick(state.config.rescue_interval, &mut shutdown).await {
        match state.store.rescue_expired(RESCUE_BATCH).await {
            Ok(report) => {
                let rescued = report.retried + report.dead;
                if rescued > 0 {
                    info!(retried = report.retried, dead = report.dead, "expired leases rescued");
                }
                state.metrics.lease_rescues.inc_by(rescued);
                state.metrics.jobs_dead.inc_by(report.dead);
            }
            Err(err) => warn!(%err, "lease rescue failed; will retry"),
        }
    }
}

/// Refreshes the queue gauges from the database every `metrics_interval`.
pub async fn refresh_metrics(state: AppState, mut shutdown: watch::Receiver<bool>) {
    loop {
        match state.store.queue_stats().await {
            Ok(stats) => {
                let m = &state.metrics;
                m.jobs.reset();
                for count in &stats.by_kind_state {
                    m.jobs
                        .with_label_values(&[count.kind.as_str(), count.state.as_str()])
                        .set(count.count as i64);
                }
                m.queue_ready.set(stats.ready as i64);
                m.queue_scheduled.set(stats.scheduled as i64);
                m.queue_oldest_ready_age
                    .set(stats.oldest_ready_age.map_or(0.0, |d| d.as_secs_f64()));
                m.leases_expired.set(stats.expired_leases as i64);
                m.job_retries.set(stats.failures_total as i64);
            }
            Err(err) => warn!(%err, "metrics refresh failed; will retry"),
        }
        if !tick(state.config.metrics_interval, &mut shutdown).await {
            return;
        }
    }
}
