//! Batch creation, artifacts and cancellation.

use std::sync::Arc;
use std::time::Duration;

use uuid::Uuid;

use super::fixtures::{self, claim};
use crate::{
    CompleteOutcome, Completion, HeartbeatStatus, JobState, LeaseRejection, NewArtifact,
    Sha256Digest, Store, StoreError,
};

/// A batch, its objects, artifacts and initial jobs are stored as given.
pub async fn create_batch_stores_everything(store: Arc<dyn Store>) {
    let mut batch = fixtures::batch(2, 3, 4);
    let labels = NewArtifact::new("application/json", b"[0,0,1,1]".to_vec());
    batch.objects[0].labels = Some(labels.digest());
    batch.artifacts.push(labels.clone());
    batch.artifacts.push(labels.clone()); // the same blob twice is stored once
    let created = store.create_batch(batch.clone()).await.expect("create");
    assert_eq!(created.batch_id, batch.id);
    assert_eq!((created.objects, created.jobs, created.new_artifacts), (2, 2, 3));

    let info = store.batch(batch.id).await.expect("batch").expect("stored");
    assert_eq!(info.state, "active");
    assert_eq!(info.priority, 3);
    assert_eq!(info.options, batch.options);

    let object = store.object(batch.objects[0].id).await.expect("object").expect("stored");
    assert_eq!(object.batch_id, batch.id);
    assert_eq!(object.name, "object_000");
    assert_eq!(object.mesh, batch.objects[0].mesh);
    assert_eq!(object.labels, Some(labels.digest()));
    assert_eq!(object.part_names, ["handle", "body"]);
    assert_eq!(object.prepared, None);

    let jobs = store.batch_jobs(batch.id).await.expect("jobs");
    assert_eq!(jobs.len(), 2);
    for (job, object) in jobs.iter().zip(&batch.objects) {
        assert_eq!(job.state, JobState::Available);
        assert_eq!((job.attempt, job.failures, job.max_attempts, job.priority), (0, 0, 4, 3));
        assert_eq!(job.object_id, Some(object.id));
        assert_eq!(job.kind, fixtures::NOOP);
    }
    let stored = store.get_artifact(labels.digest()).await.expect("get").expect("stored");
    assert_eq!(stored.data, labels.data);
    assert_eq!(stored.media_type, "application/json");
}

/// A batch with a bad reference stores nothing at all; an existing id is a conflict.
pub async fn create_batch_is_all_or_nothing(store: Arc<dyn Store>) {
    let mut bad = fixtures::batch(2, 0, 3);
    // The second object names a mesh that is neither in the batch nor stored.
    bad.objects[1].mesh = Sha256Digest::of(b"not uploaded");
    let err = store.create_batch(bad.clone()).await.expect_err("missing mesh must be refused");
    assert!(matches!(err, StoreError::InvalidInput(_)), "{err}");
    assert!(store.batch(bad.id).await.expect("batch").is_none());
    assert!(store.object(bad.objects[0].id).await.expect("object").is_none());
    assert!(!store.has_artifact(bad.artifacts[0].digest()).await.expect("has"));
    assert!(claim(store.as_ref(), "w", 10).await.is_empty());
    // Text the database cannot hold (a NUL character) is bad input too, and stores nothing.
    let mut nul = fixtures::batch(2, 0, 3);
    nul.objects[1].name = "mug\0".into();
    let err = store.create_batch(nul.clone()).await.expect_err("a NUL must be refused");
    assert!(matches!(err, StoreError::InvalidInput(_)), "{err}");
    assert!(store.batch(nul.id).await.expect("batch").is_none());
    assert!(store.object(nul.objects[0].id).await.expect("object").is_none());

    let good = fixtures::batch(1, 0, 3);
    store.create_batch(good.clone()).await.expect("create");
    let mut again = fixtures::batch(1, 0, 3);
    again.id = good.id;
    let err = store.create_batch(again.clone()).await.expect_err("duplicate id");
    assert!(matches!(err, StoreError::Conflict(_)), "{err}");
    assert!(store.object(again.objects[0].id).await.expect("object").is_none());
    assert_eq!(store.batch_jobs(good.id).await.expect("jobs").len(), 1);
}

/// Artifacts are keyed by the SHA-256 of their bytes; putting twice is harmless.
pub async fn artifact_put_is_idempotent(store: Arc<dyn Store>) {
    let artifact = NewArtifact::new("text/plain", b"abc".to_vec());
    let first = store.put_artifact(artifact.clone()).await.expect("put");
    // FIPS 180-2, appendix B.1.
    assert_eq!(first.to_hex(), "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad");
    let second = store
        .put_artifact(NewArtifact::new("application/octet-stream", b"abc".to_vec()))
        .await
        .expect("put again");
    assert_eq!(first, second);
    let stored = store.get_artifact(first).await.expect("get").expect("stored");
    assert_eq!(stored.data, b"abc");
    assert_eq!(stored.media_type, "text/plain", "the first put's media type wins");
    let unknown = Sha256Digest::of(b"never stored");
    assert!(!store.has_artifact(unknown).await.expect("has"));
    assert!(store.get_artifact(unknown).await.expect("get").is_none());
}

/// Cancelling stops queued jobs at once and tells running ones through the heartbeat.
pub async fn cancel_batch_stops_queued_and_tells_running(store: Arc<dyn Store>) {
    let doomed = fixtures::batch(3, 0, 3);
    let other = fixtures::batch(1, 0, 3);
    store.create_batch(doomed.clone()).await.expect("create");
    let running = claim(store.as_ref(), "w1", 1).await.remove(0);
    assert_eq!(running.batch_id, doomed.id);
    store.create_batch(other.clone()).await.expect("create other");

    let report = store.cancel_batch(doomed.id).await.expect("cancel");
    assert_eq!((report.queued, report.running), (2, 1));
    let info = store.batch(doomed.id).await.expect("batch").expect("stored");
    assert_eq!(info.state, "cancelled");
    assert!(info.cancelled_at.is_some());

    let beat = store.heartbeat(&[running.lease], Duration::from_secs(60)).await.expect("beat");
    assert_eq!(beat, [HeartbeatStatus::Cancelled]);
    let outcome = store.complete(running.lease, Completion::default()).await.expect("complete");
    assert_eq!(
        outcome,
        CompleteOutcome::Rejected(LeaseRejection::Stale { state: JobState::Cancelled, attempt: 1 })
    );
    for job in store.batch_jobs(doomed.id).await.expect("jobs") {
        assert_eq!(job.state, JobState::Cancelled);
    }
    // Only the other batch's job is left to claim.
    let left = claim(store.as_ref(), "w2", 10).await;
    assert_eq!(left.len(), 1);
    assert_eq!(left[0].batch_id, other.id);

    let again = store.cancel_batch(doomed.id).await.expect("cancel twice");
    assert_eq!((again.queued, again.running), (0, 0));
    let err = store.cancel_batch(Uuid::new_v4()).await.expect_err("unknown batch");
    assert!(matches!(err, StoreError::NotFound { .. }), "{err}");
}
