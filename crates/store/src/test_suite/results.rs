//! What completions store: grasps, yields, object findings; and the queue figures.

use std::collections::BTreeMap;
use std::sync::Arc;

use super::fixtures::{self, claim};
use crate::{
    CompleteOutcome, Completion, JobState, NewArtifact, NewPart, ObjectPrepared, PartYield, Store,
};

/// Grasps are ingested in bulk; a candidate stored already is skipped, never duplicated, and
/// records read back equal to what was ingested.
pub async fn grasp_ingestion_is_idempotent(store: Arc<dyn Store>) {
    let batch = fixtures::batch(1, 0, 3);
    store.create_batch(batch.clone()).await.expect("create");
    let object = batch.objects[0].id;
    let first_shard: Vec<_> = (0..50).map(|i| fixtures::grasp("handle", "wrap", 9, i)).collect();
    // Overlaps the first shard on 30..50 and adds 50..60, plus the same indices in another style.
    let mut second_shard: Vec<_> =
        (30..60).map(|i| fixtures::grasp("handle", "wrap", 9, i)).collect();
    second_shard.extend((0..5).map(|i| fixtures::grasp("handle", "pinch", 9, i)));

    let job = claim(store.as_ref(), "w", 1).await.remove(0);
    let follow = crate::NewJob::new("validate_part", format!("v/{object}"), serde_json::json!({}));
    let done = store
        .complete(
            job.lease,
            Completion {
                grasps: fixtures::packed(&first_shard),
                follow_ups: vec![follow],
                ..Completion::default()
            },
        )
        .await
        .expect("complete");
    assert!(
        matches!(done, CompleteOutcome::Completed { grasps_inserted: 50, grasps_existing: 0, .. }),
        "{done:?}"
    );
    let validate = claim(store.as_ref(), "w", 1).await.remove(0);
    let done = store
        .complete(
            validate.lease,
            Completion { grasps: fixtures::packed(&second_shard), ..Completion::default() },
        )
        .await
        .expect("complete");
    assert!(
        matches!(done, CompleteOutcome::Completed { grasps_inserted: 15, grasps_existing: 20, .. }),
        "{done:?}"
    );

    let stored = store.object_grasps(object).await.expect("grasps");
    assert_eq!(stored.len(), 65);
    let mut expected: BTreeMap<(String, u64), _> = BTreeMap::new();
    for g in first_shard.iter().chain(&second_shard) {
        expected.entry((g.style.clone(), g.index)).or_insert(g);
    }
    for row in &stored {
        assert_eq!(row.object_id, object);
        let want =
            expected.get(&(row.record.style.clone(), row.record.index)).expect("expected grasp");
        assert_eq!(&&row.record, want);
    }
    let ids: Vec<i64> = stored.iter().map(|g| g.id).collect();
    assert!(ids.windows(2).all(|w| w[0] < w[1]), "ids increase in insertion order");
}

/// Yields and rejection counts of shards add up per part and style.
pub async fn yields_accumulate_across_shards(store: Arc<dyn Store>) {
    let batch = fixtures::batch(2, 0, 3);
    store.create_batch(batch.clone()).await.expect("create");
    let object = batch.objects[0].id;
    let shard = |style: &str, candidates, valid, pen, grav: u64| PartYield {
        part: "handle".into(),
        style: style.into(),
        candidates,
        valid,
        rejections: BTreeMap::from([
            ("penetration".to_string(), pen),
            ("gravity_+x".to_string(), grav),
        ]),
    };
    // Two validation shards of the first object: the second is a follow-up of the first.
    let first = claim(store.as_ref(), "w", 1).await.remove(0);
    assert_eq!(first.object_id, Some(object));
    let follow =
        crate::NewJob::new("validate_part", format!("v/{object}/1"), serde_json::json!({}));
    let completion = Completion {
        yields: vec![shard("wrap", 100, 20, 50, 30), shard("pinch", 10, 1, 9, 0)],
        follow_ups: vec![follow],
        ..Completion::default()
    };
    store.complete(first.lease, completion).await.expect("complete");
    let second = store
        .claim(&crate::ClaimRequest {
            kinds: vec!["validate_part".into()],
            ..fixtures::request("w", 1, std::time::Duration::from_secs(60))
        })
        .await
        .expect("claim")
        .remove(0);
    assert_eq!(second.object_id, Some(object), "follow-ups inherit the object");
    let completion =
        Completion { yields: vec![shard("wrap", 200, 60, 100, 40)], ..Completion::default() };
    store.complete(second.lease, completion).await.expect("complete");

    let yields = store.object_yields(object).await.expect("yields");
    assert_eq!(yields.len(), 2);
    let (pinch, wrap) = (&yields[0], &yields[1]);
    assert_eq!((pinch.style.as_str(), pinch.candidates, pinch.valid), ("pinch", 10, 1));
    assert_eq!((wrap.part.as_str(), wrap.style.as_str()), ("handle", "wrap"));
    assert_eq!((wrap.candidates, wrap.valid), (300, 80));
    assert_eq!(
        wrap.rejections,
        BTreeMap::from([("gravity_+x".into(), 70), ("penetration".into(), 150)])
    );
    assert!(store.object_yields(batch.objects[1].id).await.expect("yields").is_empty());
}

/// The prepare job's findings land on the object and its parts, with its artifact.
pub async fn prepare_completion_records_the_object(store: Arc<dyn Store>) {
    let mut batch = fixtures::batch(1, 0, 3);
    batch.objects[0].parts = vec![NewPart {
        name: "handle".into(),
        category: String::new(),
        obb: None,
        info: serde_json::json!({}),
    }];
    store.create_batch(batch.clone()).await.expect("create");
    let job = claim(store.as_ref(), "w", 1).await.remove(0);
    let prepared = NewArtifact::new("application/x-dexgrasp-prepared", vec![7u8; 4096]);
    let obb = serde_json::json!({ "center": [0.0, 0.0, 0.05], "half_extents": [0.01, 0.02, 0.03] });
    let completion = Completion {
        artifacts: vec![prepared.clone()],
        object_prepared: Some(ObjectPrepared {
            prepared: Some(prepared.digest()),
            transform: Some(serde_json::json!({ "scale": 0.5, "translation": [0.0, 0.0, 0.0] })),
            category: Some("cup".into()),
            info: serde_json::json!({ "convex_pieces": 12 }),
            parts: vec![
                NewPart {
                    name: "handle".into(),
                    category: "handle".into(),
                    obb: Some(obb.clone()),
                    info: serde_json::json!({}),
                },
                NewPart {
                    name: "body".into(),
                    category: "body".into(),
                    obb: None,
                    info: serde_json::json!({}),
                },
            ],
        }),
        ..Completion::default()
    };
    store.complete(job.lease, completion).await.expect("complete");
    let object = store.object(batch.objects[0].id).await.expect("object").expect("stored");
    assert_eq!(object.prepared, Some(prepared.digest()));
    assert_eq!(object.category, "cup");
    assert_eq!(object.info, serde_json::json!({ "convex_pieces": 12 }));
    assert_eq!(
        object.transform,
        Some(serde_json::json!({ "scale": 0.5, "translation": [0.0, 0.0, 0.0] }))
    );
    let names: Vec<&str> = object.parts.iter().map(|p| p.name.as_str()).collect();
    assert_eq!(names, ["body", "handle"]);
    assert_eq!(object.parts[1].obb, Some(obb));
    assert_eq!(object.parts[1].category, "handle");
    let blob = store.get_artifact(prepared.digest()).await.expect("get").expect("stored");
    assert_eq!(blob.data, prepared.data);
}

/// Queue figures count jobs by kind and state, ready and waiting ones, and expired leases.
pub async fn queue_stats_reflect_the_jobs(store: Arc<dyn Store>) {
    let empty = store.queue_stats().await.expect("stats");
    assert_eq!((empty.ready, empty.oldest_ready_age), (0, None));
    store.create_batch(fixtures::batch(5, 0, 3)).await.expect("create");
    let jobs = claim(store.as_ref(), "w", 3).await;
    store.complete(jobs[0].lease, Completion::default()).await.expect("complete");
    let failure = crate::Failure { message: "x".into(), retryable: true };
    store.fail(jobs[1].lease, failure).await.expect("fail");
    let stats = store.queue_stats().await.expect("stats");
    let count = |state: JobState| {
        stats
            .by_kind_state
            .iter()
            .filter(|c| c.state == state && c.kind == fixtures::NOOP)
            .map(|c| c.count)
            .sum::<u64>()
    };
    assert_eq!(count(JobState::Completed), 1);
    assert_eq!(count(JobState::Running), 1);
    assert_eq!(count(JobState::Available), 3);
    assert_eq!((stats.ready, stats.scheduled), (2, 1));
    assert!(stats.oldest_ready_age.is_some());
    assert_eq!((stats.expired_leases, stats.failures_total, stats.rescues_total), (0, 1, 0));
}
