//! Builders shared by the suite's tests.

use std::collections::BTreeMap;
use std::time::Duration;

use dexgrasp_format::{GraspRecord, Validation, Wrist};
use uuid::Uuid;

use crate::{
    BatchOptions, ClaimRequest, ClaimedJob, NewArtifact, NewBatch, NewJob, NewObject, Store,
};

/// Kind of the suite's jobs.
pub const NOOP: &str = "noop";

/// A batch of `objects` objects with one `noop` job each, priority `priority`, `max_attempts`.
pub fn batch(objects: usize, priority: i32, max_attempts: u32) -> NewBatch {
    let id = Uuid::new_v4();
    let mut artifacts = Vec::new();
    let mut new_objects = Vec::new();
    let mut jobs = Vec::new();
    for i in 0..objects {
        let mesh = NewArtifact::new("model/obj", format!("o {id} {i}\nv 0 0 0\n").into_bytes());
        let object_id = Uuid::new_v4();
        new_objects.push(NewObject {
            id: object_id,
            name: format!("object_{i:03}"),
            category: "mug".into(),
            mesh: mesh.digest(),
            labels: None,
            part_names: vec!["handle".into(), "body".into()],
            parts: Vec::new(),
        });
        artifacts.push(mesh);
        let mut job =
            NewJob::new(NOOP, format!("{NOOP}/{object_id}"), serde_json::json!({ "i": i }));
        job.object_id = Some(object_id);
        jobs.push(job);
    }
    NewBatch {
        id,
        name: format!("test batch {id}"),
        options: BatchOptions { priority, max_attempts, ..BatchOptions::default() },
        artifacts,
        objects: new_objects,
        jobs,
    }
}

/// A claim of up to `limit` jobs of any kind for `worker`, leased for `lease`.
pub fn request(worker: &str, limit: u32, lease: Duration) -> ClaimRequest {
    ClaimRequest { worker_id: worker.into(), kinds: Vec::new(), limit, lease_duration: lease }
}

/// Claims up to `limit` jobs with a 60 s lease, failing the test on error.
pub async fn claim(store: &dyn Store, worker: &str, limit: u32) -> Vec<ClaimedJob> {
    store.claim(&request(worker, limit, Duration::from_secs(60))).await.expect("claim")
}

/// Claims until a job shows up or `deadline` passes (for jobs waiting out a backoff).
pub async fn claim_within(
    store: &dyn Store,
    worker: &str,
    deadline: Duration,
) -> Option<ClaimedJob> {
    let until = std::time::Instant::now() + deadline;
    loop {
        if let Some(job) = claim(store, worker, 1).await.into_iter().next() {
            return Some(job);
        }
        if std::time::Instant::now() > until {
            return None;
        }
        tokio::time::sleep(Duration::from_millis(20)).await;
    }
}

/// A validated grasp record for `part`/`style` with candidate `index` of `seed`.
pub fn grasp(part: &str, style: &str, seed: u64, index: u64) -> GraspRecord {
    let joints: BTreeMap<String, f64> = (0..22)
        .map(|j| (format!("rh_J{j:02}"), 0.01 * (j as f64) + 0.001 * index as f64))
        .collect();
    GraspRecord {
        schema: dexgrasp_format::SCHEMA_VERSION,
        object: "mug".into(),
        part: part.into(),
        style: style.into(),
        seed,
        index,
        hand: "shadow_right".into(),
        object_transform: None,
        wrist: Wrist {
            translation: [0.01 * index as f64, 0.0, 0.1],
            quat_wxyz: [1.0, 0.0, 0.0, 0.0],
        },
        joints: joints.clone(),
        energy: BTreeMap::from([("total".to_string(), 1.5)]),
        config_hash: "abc123".into(),
        validation: Some(Validation {
            valid: true,
            reasons: Vec::new(),
            pen_mm: 1.25,
            spen_mm: 0.5,
            gravity: BTreeMap::new(),
            q1: 0.01 * (index % 7) as f64,
            contact_fingers: vec!["thumb".into(), "index".into(), "palm".into()],
            touches_part: true,
            grasps_part: true,
            caption: format!("Grasp the {part} of the mug object, with contacts on thumb, index"),
            pregrasp: joints.clone(),
            squeeze: joints,
        }),
    }
}
