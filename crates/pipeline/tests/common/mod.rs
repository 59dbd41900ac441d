//! Helpers shared by the pipeline's integration tests: the example mug as a prepare job with
//! settings small enough for two cores, and JSON pointers into a value.

#![allow(dead_code)] // each test file uses its own subset

use std::path::PathBuf;
use std::sync::Arc;

use dexgrasp_pipeline::prepare::{self, ObjectOptions, PrepareInput};
use dexgrasp_pipeline::{ArtifactSet, FollowUp};
use serde_json::json;
use uuid::Uuid;

pub fn example(file: &str) -> Vec<u8> {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../examples/objects").join(file);
    std::fs::read(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

/// Settings small enough for a unit test on two cores (coarse grid, few samples, few
/// optimiser iterations, short gravity pushes); the DAG is the production one.
pub fn tiny_config() -> serde_json::Value {
    json!({
        "prepare": {"samples_per_part": 256, "sdf_spacing": 0.005, "sdf_exact_band": 0.01,
                    "vhacd_resolution": 16},
        "synth": {"optim": {"iterations": 20}},
        "validate": {"sim": {"push_duration_s": 0.5}},
    })
}

pub const STYLES: usize = 2;
pub const MUG_ID: Uuid = Uuid::from_u128(0x006d_7567);
pub const INITS: u32 = 4;
pub const SHARD: u32 = 2;

pub fn mug_job() -> (FollowUp, ArtifactSet) {
    let mesh = example("mug/mug.obj");
    let mut artifacts = ArtifactSet::new();
    let digest = dexgrasp_pipeline::digest_hex(&mesh);
    artifacts.insert(digest.clone(), Arc::new(mesh));
    let input = PrepareInput {
        object_id: MUG_ID,
        name: "mug".into(),
        category: "mug".into(),
        mesh: digest,
        mesh_file: "mug.obj".into(),
        face_labels: None,
        part_names: None,
        real_size: None,
        labels_checksum: None,
        single_part: None,
        options: ObjectOptions {
            styles: vec!["wrap".into(), "pinch".into()],
            inits_per_part: INITS,
            shard_size: SHARD,
            seed: 7,
            config: tiny_config(),
        },
    };
    (prepare::job(&input), artifacts)
}

/// JSON pointers to every value inside `value` (not the root itself), depth first.
pub fn pointers(value: &serde_json::Value) -> Vec<String> {
    let mut out = Vec::new();
    let mut stack = vec![(String::new(), value)];
    while let Some((at, v)) = stack.pop() {
        if !at.is_empty() {
            out.push(at.clone());
        }
        if let Some(map) = v.as_object() {
            // Keys are escaped as JSON pointers spell them.
            let key = |k: &str| k.replace('~', "~0").replace('/', "~1");
            stack.extend(map.iter().map(|(k, child)| (format!("{at}/{}", key(k)), child)));
        } else if let Some(items) = v.as_array() {
            stack.extend(items.iter().enumerate().map(|(i, child)| (format!("{at}/{i}"), child)));
        }
    }
    out
}
