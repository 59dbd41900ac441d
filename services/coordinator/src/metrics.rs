//! Prometheus metrics. Names follow `docs/metrics` conventions: `snake_case`, unit suffixes,
//! `_total` on counters.
//!
//! | metric | type | labels | meaning |
//! | --- | --- | --- | --- |
//! | `dexgrasp_jobs_completed_total` | counter | kind | completions committed |
//! | `dexgrasp_jobs_failed_total` | counter | kind, outcome (`retrying`, `dead`) | failures reported by workers |
//! | `dexgrasp_jobs` | gauge | kind, state | jobs by kind and state (refreshed) |
//! | `dexgrasp_queue_ready_jobs` | gauge | | claimable now |
//! | `dexgrasp_queue_scheduled_jobs` | gauge | | waiting for their backoff |
//! | `dexgrasp_queue_oldest_ready_age_seconds` | gauge | | wait of the oldest claimable job |
//! | `dexgrasp_leases_granted_total` | counter | kind | leases handed out |
//! | `dexgrasp_leases_expired` | gauge | | running jobs whose lease ran out, awaiting rescue |
//! | `dexgrasp_lease_rescues_total` | counter | | expired leases rescued by this process |
//! | `dexgrasp_job_retries_total` | gauge | | failures summed over all jobs (from the database) |
//! | `dexgrasp_jobs_dead_total` | counter | | jobs this process sent to `dead` |
//! | `dexgrasp_stale_reports_total` | counter | op | heartbeats/completions/failures for stale leases |
//! | `dexgrasp_grasps_stored_total` | counter | | grasp rows inserted |
//! | `dexgrasp_job_duration_seconds` | histogram | kind | run time reported by the worker |
//! | `dexgrasp_completion_commit_seconds` | histogram | kind | time to commit a completion |

use prometheus::{
    Encoder, Gauge, HistogramOpts, HistogramVec, IntCounter, IntCounterVec, IntGauge, IntGaugeVec,
    Opts, Registry, TextEncoder,
};

/// The coordinator's metrics and their registry.
#[derive(Debug, Clone)]
pub struct Metrics {
    /// The registry everything below is registered in.
    pub registry: Registry,
    /// Completions by kind.
    pub jobs_completed: IntCounterVec,
    /// Failures by kind and outcome.
    pub jobs_failed: IntCounterVec,
    /// Jobs by kind and state.
    pub jobs: IntGaugeVec,
    /// Claimable jobs.
    pub queue_ready: IntGauge,
    /// Jobs waiting for their backoff.
    pub queue_scheduled: IntGauge,
    /// Age of the oldest claimable job, seconds.
    pub queue_oldest_ready_age: Gauge,
    /// Leases granted by kind.
    pub leases_granted: IntCounterVec,
    /// Expired leases not yet rescued.
    pub leases_expired: IntGauge,
    /// Rescues done by this process.
    pub lease_rescues: IntCounter,
    /// Failures summed over all jobs.
    pub job_retries: IntGauge,
    /// Jobs sent to dead by this process.
    pub jobs_dead: IntCounter,
    /// Reports for stale leases, by operation.
    pub stale_reports: IntCounterVec,
    /// Grasp rows inserted.
    pub grasps_stored: IntCounter,
    /// Worker-reported job run time by kind, seconds.
    pub job_duration: HistogramVec,
    /// Completion commit time by kind, seconds.
    pub completion_commit: HistogramVec,
}

impl Default for Metrics {
    fn default() -> Self {
        Self::new()
    }
}

impl Metrics {
    /// Creates and registers every metric in a fresh registry.
    pub fn new() -> Self {
        let registry = Registry::new();
        // Names and label sets are constants, so creating and registering them cannot fail
        // except by a programming error caught by this crate's tests.
        let counter_vec = |name: &str, help: &str, labels: &[&str]| {
            let m = IntCounterVec::new(Opts::new(name, help), labels).expect("valid metric");
            registry.register(Box::new(m.clone())).expect("unique metric");
            m
        };
        let counter = |name: &str, help: &str| {
            let m = IntCounter::new(name, help).expect("valid metric");
            registry.register(Box::new(m.clone())).expect("unique metric");
            m
        };
        let gauge = |name: &str, help: &str| {
            let m = IntGauge::new(name, help).expect("valid metric");
            registry.register(Box::new(m.clone())).expect("unique metric");
            m
        };
        let histogram = |name: &str, help: &str| {
            let buckets = vec![0.001, 0.005, 0.02, 0.1, 0.5, 1.0, 5.0, 20.0, 60.0, 300.0];
            let m = HistogramVec::new(HistogramOpts::new(name, help).buckets(buckets), &["kind"])
                .expect("valid metric");
            registry.register(Box::new(m.clone())).expect("unique metric");
            m
        };
        let jobs = IntGaugeVec::new(
            Opts::new("dexgrasp_jobs", "Jobs by kind and state"),
            &["kind", "state"],
        )
        .expect("valid metric");
        registry.register(Box::new(jobs.clone())).expect("unique metric");
        let oldest = Gauge::new(
            "dexgrasp_queue_oldest_ready_age_seconds",
            "Wait of the oldest claimable job, seconds",
        )
        .expect("valid metric");
        registry.register(Box::new(oldest.clone())).expect("unique metric");
        Self {
            jobs_completed: counter_vec(
                "dexgrasp_jobs_completed_total",
                "Completions committed",
                &["kind"],
            ),
            jobs_failed: counter_vec(
                "dexgrasp_jobs_failed_total",
                "Failures reported by workers",
                &["kind", "outcome"],
            ),
            jobs,
            queue_ready: gauge("dexgrasp_queue_ready_jobs", "Jobs claimable now"),
            queue_scheduled: gauge(
                "dexgrasp_queue_scheduled_jobs",
                "Available jobs waiting for their retry backoff",
            ),
            queue_oldest_ready_age: oldest,
            leases_granted: counter_vec(
                "dexgrasp_leases_granted_total",
                "Leases handed to workers",
                &["kind"],
            ),
            leases_expired: gauge(
                "dexgrasp_leases_expired",
                "Running jobs whose lease expired, awaiting rescue",
            ),
            lease_rescues: counter(
                "dexgrasp_lease_rescues_total",
                "Expired leases rescued by this coordinator",
            ),
            job_retries: gauge(
                "dexgrasp_job_retries_total",
                "Failures (errors and expired leases) summed over all jobs",
            ),
            jobs_dead: counter("dexgrasp_jobs_dead_total", "Jobs this coordinator sent to dead"),
            stale_reports: counter_vec(
                "dexgrasp_stale_reports_total",
                "Reports for leases that were no longer current",
                &["op"],
            ),
            grasps_stored: counter("dexgrasp_grasps_stored_total", "Grasp rows inserted"),
            job_duration: histogram(
                "dexgrasp_job_duration_seconds",
                "Job run time reported by workers, seconds",
            ),
            completion_commit: histogram(
                "dexgrasp_completion_commit_seconds",
                "Time to commit a completion, seconds",
            ),
            registry,
        }
    }

    /// The Prometheus text exposition of every metric.
    pub fn render(&self) -> String {
        let mut out = Vec::new();
        // Encoding into a Vec only fails on a malformed metric family, which registration rules out.
        let _ = TextEncoder::new().encode(&self.registry.gather(), &mut out);
        String::from_utf8_lossy(&out).into_owned()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn completed_counter_renders_with_its_kind_label() {
        let m = Metrics::new();
        m.jobs_completed.with_label_values(&["echo"]).inc_by(3);
        let text = m.render();
        assert!(text.contains("dexgrasp_jobs_completed_total{kind=\"echo\"} 3"), "{text}");
    }
}
