//! `dexgrasp inspect`: load and prepare one object, print what was found as one JSON document.

use std::path::PathBuf;

use anyhow::Context as _;
use dexgrasp_mesh::{prepare, LoadOptions, PrepareConfig};
use serde_json::json;

/// Arguments of `dexgrasp inspect`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// The object: a mesh (OBJ, STL, PLY, glTF, GLB), an object manifest (JSON/TOML) or an
    /// object folder (holding `object.toml` or `object.json`).
    pub object: PathBuf,
    /// Object category used in captions (default: the manifest's, else the file stem).
    #[arg(long = "name")]
    pub name: Option<String>,
    /// Per-face labels in SAMesh's format (needs --part-names).
    #[arg(long, requires = "part_names")]
    pub labels: Option<PathBuf>,
    /// Map from label to part name (needs --labels).
    #[arg(long = "part-names", requires = "labels")]
    pub part_names: Option<PathBuf>,
    /// Real size of the object as its bounding-box diagonal, m.
    #[arg(long)]
    pub real_size: Option<f64>,
}

/// Runs the subcommand.
pub fn run(args: Args) -> anyhow::Result<()> {
    let opts = LoadOptions {
        labels: args.labels,
        part_names: args.part_names,
        category: args.name,
        real_size: args.real_size,
        ..LoadOptions::default()
    };
    let loaded = super::load_object(&args.object, &opts)?;
    let prepared = prepare(loaded, &PrepareConfig::default())
        .with_context(|| format!("preparing {}", args.object.display()))?;
    let parts: Vec<_> = prepared
        .parts
        .iter()
        .map(|p| {
            json!({
                "name": p.name,
                "face_count": p.face_count,
                "area": p.area,
                "obb": {
                    "center": [p.obb.center.x, p.obb.center.y, p.obb.center.z],
                    "axes": p.obb.axes.iter().map(|a| [a.x, a.y, a.z]).collect::<Vec<_>>(),
                    "extents": [p.obb.extents.x, p.obb.extents.y, p.obb.extents.z],
                },
                "category": p.category.as_str(),
                "principal_direction": [
                    p.principal_direction.x,
                    p.principal_direction.y,
                    p.principal_direction.z
                ],
            })
        })
        .collect();
    let t = &prepared.transform;
    let doc = json!({
        "object": {
            "category": prepared.category,
            "vertex_count": prepared.mesh.vertices.len(),
            "face_count": prepared.mesh.faces.len(),
            "transform": {
                "scale": t.scale,
                "translation": [t.translation.x, t.translation.y, t.translation.z],
            },
            "watertight": prepared.watertight,
            "repair_path": prepared.repair_path,
            "repairs": prepared.repairs,
            "convex_pieces": prepared.convex_pieces.len(),
        },
        "parts": parts,
    });
    println!("{}", serde_json::to_string_pretty(&doc)?);
    Ok(())
}
