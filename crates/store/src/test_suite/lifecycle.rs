//! Claims, heartbeats, fenced completion and release.

use std::sync::Arc;
use std::time::Duration;

use chrono::Utc;

use super::fixtures::{self, claim, claim_within};
use crate::{
    AttemptOutcome, CompleteOutcome, Completion, HeartbeatStatus, JobState, Lease, LeaseRejection,
    NewJob, ReleaseOutcome, Store,
};

/// A claim bumps the attempt, sets the lease and the worker, and hands each job out once.
pub async fn claim_leases_and_bumps_attempt(store: Arc<dyn Store>) {
    let batch = fixtures::batch(1, 0, 3);
    store.create_batch(batch.clone()).await.expect("create");
    let before = Utc::now();
    let claimed = store
        .claim(&fixtures::request("worker-a", 5, Duration::from_secs(30)))
        .await
        .expect("claim");
    assert_eq!(claimed.len(), 1);
    let job = &claimed[0];
    assert_eq!(job.lease.attempt, 1);
    assert_eq!(job.payload, serde_json::json!({ "i": 0 }));
    assert_eq!(job.object_id, Some(batch.objects[0].id));
    let lease_s = (job.lease_expires_at - before).num_milliseconds() as f64 / 1000.0;
    assert!((29.0..=31.0).contains(&lease_s), "lease of {lease_s} s");

    let stored = store.job(job.lease.job_id).await.expect("job").expect("stored");
    assert_eq!(stored.state, JobState::Running);
    assert_eq!(stored.attempt, 1);
    assert_eq!(stored.worker_id.as_deref(), Some("worker-a"));
    assert!(stored.started_at.is_some());
    assert!(
        claim(store.as_ref(), "worker-b", 5).await.is_empty(),
        "a running job is not claimable"
    );
}

/// Heartbeats renew the current attempt's lease only; replies keep the request's order.
pub async fn heartbeat_renews_only_the_current_attempt(store: Arc<dyn Store>) {
    store.create_batch(fixtures::batch(2, 0, 3)).await.expect("create");
    let jobs =
        store.claim(&fixtures::request("w", 2, Duration::from_secs(5))).await.expect("claim");
    assert_eq!(jobs.len(), 2);
    let stale = Lease { job_id: jobs[0].lease.job_id, attempt: jobs[0].lease.attempt + 1 };
    let unknown = Lease { job_id: i64::MAX, attempt: 1 };
    let replies = store
        .heartbeat(&[jobs[1].lease, stale, unknown, jobs[0].lease], Duration::from_secs(120))
        .await
        .expect("beat");
    assert_eq!(replies.len(), 4);
    let HeartbeatStatus::Ok { lease_expires_at } = replies[0] else {
        panic!("current lease not renewed: {:?}", replies[0]);
    };
    assert!(lease_expires_at > jobs[1].lease_expires_at + chrono::Duration::seconds(100));
    assert_eq!(replies[1], HeartbeatStatus::Lost);
    assert_eq!(replies[2], HeartbeatStatus::Lost);
    assert!(matches!(replies[3], HeartbeatStatus::Ok { .. }));
    let stored = store.job(jobs[1].lease.job_id).await.expect("job").expect("stored");
    assert_eq!(stored.lease_expires_at, Some(lease_expires_at));
}

/// Only the running attempt completes; a stale or repeated completion changes nothing.
pub async fn completion_is_fenced_and_idempotent(store: Arc<dyn Store>) {
    let batch = fixtures::batch(1, 0, 3);
    store.create_batch(batch.clone()).await.expect("create");
    let job = claim(store.as_ref(), "w", 1).await.remove(0);
    let with_grasps = || Completion {
        result: Some(serde_json::json!({ "ok": true })),
        grasps: fixtures::packed(&[fixtures::grasp("handle", "wrap", 1, 0)]),
        follow_ups: vec![NewJob::new(
            "next",
            format!("next/{}", job.lease.job_id),
            serde_json::json!({}),
        )],
        ..Completion::default()
    };

    for wrong in [job.lease.attempt + 1, job.lease.attempt - 1] {
        let lease = Lease { job_id: job.lease.job_id, attempt: wrong };
        let outcome = store.complete(lease, with_grasps()).await.expect("complete");
        assert_eq!(
            outcome,
            CompleteOutcome::Rejected(LeaseRejection::Stale {
                state: JobState::Running,
                attempt: 1
            })
        );
    }
    let object = batch.objects[0].id;
    assert!(store.object_grasps(object).await.expect("grasps").is_empty());
    assert_eq!(store.batch_jobs(batch.id).await.expect("jobs").len(), 1);
    assert_eq!(
        store.job(job.lease.job_id).await.expect("job").expect("stored").state,
        JobState::Running
    );

    let outcome = store.complete(job.lease, with_grasps()).await.expect("complete");
    assert_eq!(
        outcome,
        CompleteOutcome::Completed {
            grasps_inserted: 1,
            grasps_existing: 0,
            jobs_created: 1,
            jobs_existing: 0
        }
    );
    let again = store.complete(job.lease, with_grasps()).await.expect("complete again");
    assert_eq!(again, CompleteOutcome::Rejected(LeaseRejection::AlreadyCompleted));
    assert_eq!(store.object_grasps(object).await.expect("grasps").len(), 1);
    assert_eq!(store.batch_jobs(batch.id).await.expect("jobs").len(), 2);

    let stored = store.job(job.lease.job_id).await.expect("job").expect("stored");
    assert_eq!(stored.state, JobState::Completed);
    assert_eq!(stored.result, Some(serde_json::json!({ "ok": true })));
    assert!(stored.finished_at.is_some());
    let beat = store.heartbeat(&[job.lease], Duration::from_secs(60)).await.expect("beat");
    assert_eq!(beat, [HeartbeatStatus::Lost]);
    let history = store.job_attempts(job.lease.job_id).await.expect("history");
    assert_eq!(history.len(), 1);
    assert_eq!((history[0].attempt, history[0].outcome), (1, AttemptOutcome::Completed));
    assert_eq!(history[0].worker_id.as_deref(), Some("w"));
}

/// After a lease expires and the job is claimed again, the old lease can do nothing.
pub async fn stale_attempt_after_rescue_changes_nothing(store: Arc<dyn Store>) {
    let batch = fixtures::batch(1, 0, 5);
    store.create_batch(batch.clone()).await.expect("create");
    let old =
        store.claim(&fixtures::request("slow", 1, Duration::ZERO)).await.expect("claim").remove(0);
    let rescued = store.rescue_expired(100).await.expect("rescue");
    assert_eq!((rescued.retried, rescued.dead), (1, 0));
    let new = claim_within(store.as_ref(), "fast", Duration::from_secs(5)).await.expect("reclaim");
    assert_eq!(new.lease, Lease { job_id: old.lease.job_id, attempt: 2 });

    let stale =
        CompleteOutcome::Rejected(LeaseRejection::Stale { state: JobState::Running, attempt: 2 });
    let completion = Completion {
        grasps: fixtures::packed(&[fixtures::grasp("handle", "wrap", 1, 0)]),
        ..Completion::default()
    };
    assert_eq!(store.complete(old.lease, completion.clone()).await.expect("complete"), stale);
    let failure = crate::Failure { message: "late".into(), retryable: true };
    assert!(matches!(
        store.fail(old.lease, failure).await.expect("fail"),
        crate::FailOutcome::Rejected(LeaseRejection::Stale { .. })
    ));
    assert!(matches!(
        store.release(old.lease).await.expect("release"),
        ReleaseOutcome::Rejected(LeaseRejection::Stale { .. })
    ));
    assert_eq!(
        store.heartbeat(&[old.lease], Duration::from_secs(60)).await.expect("beat"),
        [HeartbeatStatus::Lost]
    );
    let job = store.job(new.lease.job_id).await.expect("job").expect("stored");
    assert_eq!(
        (job.state, job.attempt, job.worker_id.as_deref()),
        (JobState::Running, 2, Some("fast"))
    );
    assert!(store.object_grasps(batch.objects[0].id).await.expect("grasps").is_empty());

    assert!(matches!(
        store.complete(new.lease, completion).await.expect("complete"),
        CompleteOutcome::Completed { grasps_inserted: 1, .. }
    ));
    let history = store.job_attempts(new.lease.job_id).await.expect("history");
    let outcomes: Vec<_> = history.iter().map(|a| (a.attempt, a.outcome)).collect();
    assert_eq!(outcomes, [(1, AttemptOutcome::LeaseExpired), (2, AttemptOutcome::Completed)]);
}

/// A released job is claimable at once and the release is not a failure.
pub async fn release_makes_the_job_available_at_once(store: Arc<dyn Store>) {
    store.create_batch(fixtures::batch(1, 0, 1)).await.expect("create");
    let first = claim(store.as_ref(), "draining", 1).await.remove(0);
    assert_eq!(store.release(first.lease).await.expect("release"), ReleaseOutcome::Released);
    assert!(matches!(
        store.release(first.lease).await.expect("release twice"),
        ReleaseOutcome::Rejected(LeaseRejection::Stale { state: JobState::Available, .. })
    ));
    let second = claim(store.as_ref(), "other", 1).await;
    assert_eq!(second.len(), 1, "released job must be claimable without waiting");
    assert_eq!(second[0].lease, Lease { job_id: first.lease.job_id, attempt: 2 });
    let job = store.job(first.lease.job_id).await.expect("job").expect("stored");
    // max_attempts is 1: had the release counted as a failure, the job could not run again.
    assert_eq!((job.failures, job.state), (0, JobState::Running));
    let history = store.job_attempts(first.lease.job_id).await.expect("history");
    assert_eq!(history.len(), 1);
    assert_eq!(history[0].outcome, AttemptOutcome::Released);
}

/// Follow-up jobs are created once per dedupe key, inheriting object, priority and parent.
pub async fn dag_expansion_is_idempotent(store: Arc<dyn Store>) {
    let batch = fixtures::batch(2, 7, 3);
    store.create_batch(batch.clone()).await.expect("create");
    let jobs = claim(store.as_ref(), "w", 2).await;
    assert_eq!(jobs.len(), 2);
    let follow_ups = |keys: &[&str]| -> Vec<NewJob> {
        keys.iter()
            .map(|k| NewJob::new("synthesize_part", *k, serde_json::json!({ "key": k })))
            .collect()
    };
    let first = store
        .complete(
            jobs[0].lease,
            Completion { follow_ups: follow_ups(&["s/a", "s/b", "s/a"]), ..Completion::default() },
        )
        .await
        .expect("complete");
    assert!(
        matches!(first, CompleteOutcome::Completed { jobs_created: 2, jobs_existing: 1, .. }),
        "{first:?}"
    );
    let second = store
        .complete(
            jobs[1].lease,
            Completion { follow_ups: follow_ups(&["s/b", "s/c"]), ..Completion::default() },
        )
        .await
        .expect("complete");
    assert!(
        matches!(second, CompleteOutcome::Completed { jobs_created: 1, jobs_existing: 1, .. }),
        "{second:?}"
    );

    let all = store.batch_jobs(batch.id).await.expect("jobs");
    let mut keys: Vec<&str> =
        all.iter().filter(|j| j.kind == "synthesize_part").map(|j| j.dedupe_key.as_str()).collect();
    keys.sort_unstable();
    assert_eq!(keys, ["s/a", "s/b", "s/c"]);
    let a = all.iter().find(|j| j.dedupe_key == "s/a").expect("s/a");
    assert_eq!(a.parent_job_id, Some(jobs[0].lease.job_id));
    assert_eq!(a.object_id, jobs[0].object_id);
    assert_eq!((a.priority, a.max_attempts, a.state), (7, 3, JobState::Available));
}
