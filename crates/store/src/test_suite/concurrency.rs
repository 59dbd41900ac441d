//! Several claimers and completers at once, as with several coordinator replicas.

use std::collections::BTreeSet;
use std::sync::Arc;

use super::fixtures::{self, claim};
use crate::{CompleteOutcome, Completion, JobState, LeaseRejection, NewJob, Store};

/// Eight tasks claim and complete 300 jobs concurrently: every job is handed out exactly once.
pub async fn concurrent_claimers_never_share_a_job(store: Arc<dyn Store>) {
    let mut batch_ids = Vec::new();
    for _ in 0..3 {
        let batch = fixtures::batch(100, 0, 3);
        batch_ids.push(batch.id);
        store.create_batch(batch).await.expect("create");
    }
    let mut tasks = Vec::new();
    for worker in 0..8 {
        let store = store.clone();
        tasks.push(tokio::spawn(async move {
            let mut mine = Vec::new();
            let mut empty_in_a_row = 0;
            while empty_in_a_row < 3 {
                let jobs = claim(store.as_ref(), &format!("w{worker}"), 5).await;
                if jobs.is_empty() {
                    empty_in_a_row += 1;
                    tokio::task::yield_now().await;
                    continue;
                }
                empty_in_a_row = 0;
                for job in jobs {
                    let outcome =
                        store.complete(job.lease, Completion::default()).await.expect("complete");
                    assert!(matches!(outcome, CompleteOutcome::Completed { .. }), "{outcome:?}");
                    mine.push(job.lease);
                }
            }
            mine
        }));
    }
    let mut all = Vec::new();
    for task in tasks {
        all.extend(task.await.expect("task"));
    }
    let unique: BTreeSet<_> = all.iter().map(|l| l.job_id).collect();
    assert_eq!(all.len(), unique.len(), "a job was claimed twice");
    assert_eq!(unique.len(), 300);
    for batch in batch_ids {
        for job in store.batch_jobs(batch).await.expect("jobs") {
            assert_eq!((job.state, job.attempt), (JobState::Completed, 1));
        }
    }
}

/// The same lease completed from eight tasks at once commits once, and overlapping expansions
/// from different jobs create each follow-up once.
pub async fn concurrent_completions_expand_once(store: Arc<dyn Store>) {
    let batch = fixtures::batch(4, 0, 3);
    store.create_batch(batch.clone()).await.expect("create");
    let jobs = claim(store.as_ref(), "w", 4).await;
    assert_eq!(jobs.len(), 4);
    let follow_ups: Vec<NewJob> = (0..20)
        .map(|i| {
            NewJob::new("synthesize_part", format!("shared/{i}"), serde_json::json!({ "i": i }))
        })
        .collect();

    let mut tasks = Vec::new();
    // Eight completions of the first lease, and one of each other job, all at once.
    for i in 0..11 {
        let lease = if i < 8 { jobs[0].lease } else { jobs[i - 7].lease };
        let store = store.clone();
        let completion = Completion { follow_ups: follow_ups.clone(), ..Completion::default() };
        tasks.push(tokio::spawn(async move {
            (lease, store.complete(lease, completion).await.expect("complete"))
        }));
    }
    let mut committed = BTreeSet::new();
    let mut created = 0;
    for task in tasks {
        let (lease, outcome) = task.await.expect("task");
        match outcome {
            CompleteOutcome::Completed { jobs_created, .. } => {
                assert!(committed.insert(lease.job_id), "job {} committed twice", lease.job_id);
                created += jobs_created;
            }
            CompleteOutcome::Rejected(rejection) => {
                assert_eq!(rejection, LeaseRejection::AlreadyCompleted);
                assert_eq!(lease, jobs[0].lease);
            }
        }
    }
    assert_eq!(committed.len(), 4);
    assert_eq!(created, 20);
    let all = store.batch_jobs(batch.id).await.expect("jobs");
    assert_eq!(all.iter().filter(|j| j.kind == "synthesize_part").count(), 20);
}
