//! Scheduling order: priority first, then round-robin across batches.

use std::collections::BTreeMap;
use std::sync::Arc;
use std::time::Duration;

use super::fixtures::{self, claim};
use crate::{ClaimRequest, NewJob, Store};

/// A small batch submitted after a big one is served in the first round, not after it.
pub async fn small_batch_is_not_starved(store: Arc<dyn Store>) {
    let big = fixtures::batch(60, 0, 3);
    let small = fixtures::batch(3, 0, 3);
    store.create_batch(big.clone()).await.expect("create big");
    store.create_batch(small.clone()).await.expect("create small");

    // One job at a time: the batches alternate.
    let one = claim(store.as_ref(), "w", 1).await.remove(0);
    let two = claim(store.as_ref(), "w", 1).await.remove(0);
    let mut firsts = [one.batch_id, two.batch_id];
    firsts.sort();
    let mut expected = [big.id, small.id];
    expected.sort();
    assert_eq!(firsts, expected, "the first two claims must serve both batches");

    // A bigger claim: the small batch's remaining two jobs come in the same round.
    let next = claim(store.as_ref(), "w", 4).await;
    let mut per_batch: BTreeMap<uuid::Uuid, usize> = BTreeMap::new();
    for job in &next {
        *per_batch.entry(job.batch_id).or_default() += 1;
    }
    assert_eq!(per_batch.get(&small.id), Some(&2), "claims: {per_batch:?}");
    assert_eq!(per_batch.get(&big.id), Some(&2), "claims: {per_batch:?}");
}

/// Higher priority runs first whatever the age; workers get only the kinds they run.
pub async fn priority_and_kind_filter_claims(store: Arc<dyn Store>) {
    let low = fixtures::batch(5, 0, 3);
    let mut high = fixtures::batch(2, 10, 3);
    // One of the urgent batch's jobs is of a kind the first worker does not run.
    high.jobs.push(NewJob::new("render", format!("render/{}", high.id), serde_json::json!({})));
    store.create_batch(low.clone()).await.expect("create low");
    store.create_batch(high.clone()).await.expect("create high");

    let request = ClaimRequest {
        worker_id: "w".into(),
        kinds: vec![fixtures::NOOP.into()],
        limit: 3,
        lease_duration: Duration::from_secs(60),
    };
    let claimed = store.claim(&request).await.expect("claim");
    assert_eq!(claimed.len(), 3);
    assert_eq!(claimed[0].batch_id, high.id);
    assert_eq!(claimed[1].batch_id, high.id);
    assert_eq!(claimed[2].batch_id, low.id);
    assert!(claimed.iter().all(|j| j.kind == fixtures::NOOP));
    assert_eq!(claimed[0].priority, 10);

    let renderer = ClaimRequest { kinds: vec!["render".into()], ..request };
    let rendered = store.claim(&renderer).await.expect("claim");
    assert_eq!(rendered.len(), 1);
    assert_eq!(rendered[0].kind, "render");
    assert!(store.claim(&renderer).await.expect("claim").is_empty());
}
