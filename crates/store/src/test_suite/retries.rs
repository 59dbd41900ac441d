//! Failures, backoff, dead jobs, requeue and rescue of expired leases.

use std::sync::Arc;
use std::time::Duration;

use chrono::Utc;

use super::fixtures::{self, claim, claim_within};
use super::RETRY_POLICY;
use crate::{AttemptOutcome, FailOutcome, Failure, JobState, RequeueScope, Store};

fn retryable(message: &str) -> Failure {
    Failure { message: message.into(), retryable: true }
}

/// Seconds from now until `at`.
fn seconds_until(at: chrono::DateTime<Utc>) -> f64 {
    (at - Utc::now()).num_milliseconds() as f64 / 1000.0
}

/// Retryable failures wait `base · 2^(n−1)` (minus at most half for jitter), then the job dies
/// after `max_attempts` failures with its whole error history kept.
pub async fn retryable_failure_backs_off_then_dies(store: Arc<dyn Store>) {
    let batch = fixtures::batch(1, 0, 3);
    store.create_batch(batch).await.expect("create");
    let base = RETRY_POLICY.base.as_secs_f64();
    let mut job = claim(store.as_ref(), "w", 1).await.remove(0);
    for failure_no in 1..=2 {
        let outcome =
            store.fail(job.lease, retryable(&format!("boom {failure_no}"))).await.expect("fail");
        let FailOutcome::Retrying { retry_at, failures } = outcome else {
            panic!("failure {failure_no} should retry: {outcome:?}");
        };
        assert_eq!(failures, failure_no);
        let nominal = base * 2f64.powi(failure_no - 1);
        let wait = seconds_until(retry_at);
        // Allow 150 ms of clock and round-trip slack below the jittered lower bound.
        assert!(
            wait <= nominal && wait >= nominal * (1.0 - RETRY_POLICY.jitter) - 0.15,
            "wait {wait} s, nominal {nominal} s"
        );
        assert!(
            claim(store.as_ref(), "w", 1).await.is_empty(),
            "claimable before its backoff ended"
        );
        job = claim_within(store.as_ref(), "w", Duration::from_secs(5))
            .await
            .expect("claimable after backoff");
        assert!(Utc::now() >= retry_at);
        assert_eq!(job.lease.attempt, failure_no + 1);
    }
    assert_eq!(store.fail(job.lease, retryable("boom 3")).await.expect("fail"), FailOutcome::Dead);
    let stored = store.job(job.lease.job_id).await.expect("job").expect("stored");
    assert_eq!((stored.state, stored.failures), (JobState::Dead, 3));
    assert_eq!(stored.last_error.as_deref(), Some("boom 3"));
    assert!(stored.finished_at.is_some());
    let history = store.job_attempts(job.lease.job_id).await.expect("history");
    let errors: Vec<_> =
        history.iter().map(|a| (a.outcome, a.error.as_deref(), a.retryable)).collect();
    assert_eq!(
        errors,
        [
            (AttemptOutcome::Failed, Some("boom 1"), Some(true)),
            (AttemptOutcome::Failed, Some("boom 2"), Some(true)),
            (AttemptOutcome::Failed, Some("boom 3"), Some(true)),
        ]
    );
    assert!(claim(store.as_ref(), "w", 1).await.is_empty(), "a dead job is never claimed");
}

/// A non-retryable error kills the job at once; an operator's requeue brings it back with a
/// fresh failure budget and the history intact.
pub async fn non_retryable_failure_is_dead_at_once_and_requeue_revives(store: Arc<dyn Store>) {
    let batch = fixtures::batch(2, 0, 5);
    store.create_batch(batch.clone()).await.expect("create");
    let jobs = claim(store.as_ref(), "w", 2).await;
    for job in &jobs {
        let failure = Failure { message: "mesh cannot be parsed".into(), retryable: false };
        assert_eq!(store.fail(job.lease, failure).await.expect("fail"), FailOutcome::Dead);
    }
    let first = jobs[0].lease.job_id;
    assert_eq!(store.requeue_dead(RequeueScope::Job(first)).await.expect("requeue"), 1);
    assert_eq!(store.requeue_dead(RequeueScope::Job(first)).await.expect("requeue again"), 0);
    let revived = claim(store.as_ref(), "w", 2).await;
    assert_eq!(revived.len(), 1, "only the requeued job is claimable");
    assert_eq!((revived[0].lease.job_id, revived[0].lease.attempt), (first, 2));
    assert_eq!(store.job(first).await.expect("job").expect("stored").failures, 0);
    let history = store.job_attempts(first).await.expect("history");
    assert_eq!(history.len(), 1);
    assert_eq!(history[0].error.as_deref(), Some("mesh cannot be parsed"));
    assert_eq!(history[0].retryable, Some(false));

    assert_eq!(store.requeue_dead(RequeueScope::Batch(batch.id)).await.expect("requeue batch"), 1);
    let second = claim(store.as_ref(), "w", 2).await;
    assert_eq!(second.len(), 1);
    assert_eq!(second[0].lease.job_id, jobs[1].lease.job_id);
}

/// Expired leases go through the retry path (counted as failures and rescues) until `dead`.
pub async fn expired_leases_are_rescued_then_dead(store: Arc<dyn Store>) {
    store.create_batch(fixtures::batch(1, 0, 2)).await.expect("create");
    let live = fixtures::batch(1, 0, 2);
    store.create_batch(live.clone()).await.expect("create live");
    let doomed = store
        .claim(&fixtures::request("crashy", 1, Duration::ZERO))
        .await
        .expect("claim")
        .remove(0);
    // A job with a live lease is never rescued.
    let healthy = claim(store.as_ref(), "healthy", 1).await.remove(0);
    assert_eq!(healthy.batch_id, live.id);

    let first = store.rescue_expired(100).await.expect("rescue");
    assert_eq!((first.retried, first.dead), (1, 0));
    let job = store.job(doomed.lease.job_id).await.expect("job").expect("stored");
    assert_eq!((job.state, job.failures, job.rescues), (JobState::Available, 1, 1));
    assert!(job.scheduled_at > Utc::now() - chrono::Duration::milliseconds(50), "rescue backs off");

    let until = std::time::Instant::now() + Duration::from_secs(5);
    let again = loop {
        let got =
            store.claim(&fixtures::request("crashy", 1, Duration::ZERO)).await.expect("claim");
        if let Some(j) = got.into_iter().next() {
            break j;
        }
        assert!(std::time::Instant::now() < until, "rescued job never became claimable");
        tokio::time::sleep(Duration::from_millis(20)).await;
    };
    assert_eq!(again.lease.attempt, 2);
    let second = store.rescue_expired(100).await.expect("rescue");
    assert_eq!((second.retried, second.dead), (0, 1));
    let job = store.job(doomed.lease.job_id).await.expect("job").expect("stored");
    assert_eq!((job.state, job.failures, job.rescues), (JobState::Dead, 2, 2));
    assert_eq!(
        store.job(healthy.lease.job_id).await.expect("job").expect("stored").state,
        JobState::Running
    );

    let stats = store.queue_stats().await.expect("stats");
    assert_eq!((stats.rescues_total, stats.failures_total), (2, 2));
}
