//! Prepares the bundled example objects with the default settings and prints, per object, the
//! time taken and each part's category.
//!
//! `cargo run --release -p dexgrasp-mesh --example prepare_objects`

use std::time::Instant;

use dexgrasp_mesh::{load_object, prepare, LoadOptions, PrepareConfig};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let dir = std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../examples/objects");
    for name in ["mug", "hammer", "bottle", "pan", "pot"] {
        let start = Instant::now();
        let loaded = load_object(&dir.join(name).join("object.toml"), &LoadOptions::default())?;
        let faces = loaded.mesh.faces.len();
        let obj = prepare(loaded, &PrepareConfig::default())?;
        let parts: Vec<String> = obj
            .parts
            .iter()
            .map(|p| {
                format!(
                    "{}={} (extents {:.4} {:.4} {:.4}, direction {:.3} {:.3} {:.3})",
                    p.name,
                    p.category.as_str(),
                    p.obb.extents.x,
                    p.obb.extents.y,
                    p.obb.extents.z,
                    p.principal_direction.x,
                    p.principal_direction.y,
                    p.principal_direction.z
                )
            })
            .collect();
        println!(
            "{name}: {faces} faces, {} convex pieces, grid {:?}, {:.2} s\n    {}",
            obj.convex_pieces.len(),
            obj.sdf_grid.dims,
            start.elapsed().as_secs_f64(),
            parts.join("\n    ")
        );
    }
    Ok(())
}
