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

/// `records`, packed as a worker sends them (a record the layout cannot hold panics: fixtures
/// are packable).
pub fn packed(records: &[GraspRecord]) -> Vec<dexgrasp_format::packed::PackedGrasp> {
    records
        .iter()
        .map(|r| dexgrasp_format::packed::PackedGrasp::pack(r).expect("a fixture record packs"))
        .collect()
}

/// A validated grasp record for `part`/`style` with candidate `index` of `seed`, shaped as
/// dexgrasp writes them (~3.2 kB of JSON): the Shadow hand's 22 joints at full precision in
/// `joints`, `pregrasp` and `squeeze`, every energy term, six gravity directions and a SHA-256
/// `config_hash`.
pub fn grasp(part: &str, style: &str, seed: u64, index: u64) -> GraspRecord {
    let names = [("FF", 4), ("MF", 4), ("RF", 4), ("LF", 5), ("TH", 5)]
        .into_iter()
        .flat_map(|(finger, n)| (1..=n).map(move |j| format!("rh_{finger}J{j}")));
    let joints: BTreeMap<String, f64> = names
        .enumerate()
        .map(|(j, name)| (name, (0.1 + 0.012_345_678_9 * j as f64 + 0.001 * index as f64).sin()))
        .collect();
    let shifted = |by: f64| joints.iter().map(|(n, q)| (n.clone(), q + by)).collect();
    let terms = ["total", "fc", "bar", "bar_links", "dis", "pen", "spen", "limit", "dir"];
    let energy = terms
        .iter()
        .enumerate()
        .map(|(k, term)| ((*term).to_owned(), (1.0 + k as f64 + index as f64).ln() / 7.0))
        .collect();
    let gravity = ["+x", "-x", "+y", "-y", "+z", "-z"]
        .iter()
        .enumerate()
        .map(|(k, direction)| {
            let moved = dexgrasp_format::GravityResult {
                ok: true,
                translation_mm: 0.37 * (k + 1) as f64,
                rotation_deg: 0.21 * (k + 1) as f64,
            };
            ((*direction).to_owned(), moved)
        })
        .collect();
    GraspRecord {
        schema: dexgrasp_format::SCHEMA_VERSION,
        object: "mug".into(),
        part: part.into(),
        style: style.into(),
        seed,
        index,
        hand: "shadow_right".into(),
        object_transform: Some(dexgrasp_format::ObjectTransform {
            scale: 0.123_456_789,
            translation: [0.01, -0.02, 0.03],
        }),
        wrist: Wrist {
            translation: [0.01 * index as f64, 0.0, 0.1],
            quat_wxyz: [1.0, 0.0, 0.0, 0.0],
        },
        joints: joints.clone(),
        energy,
        config_hash: "9f86d081884c7d659a2feaa0c55ad015a3bf4f1b2b0b822cd15d6c15b0f00a08".into(),
        validation: Some(Validation {
            valid: true,
            reasons: Vec::new(),
            pen_mm: 1.25,
            spen_mm: 0.5,
            gravity,
            q1: 0.01 * (index % 7) as f64,
            contact_fingers: vec!["thumb".into(), "index".into(), "palm".into()],
            touches_part: true,
            grasps_part: true,
            caption: format!("Grasp the {part} of the mug object, with contacts on thumb, index"),
            pregrasp: shifted(-0.1),
            squeeze: shifted(0.1),
        }),
    }
}
