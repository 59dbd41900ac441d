//! Writes the bundled example objects to `examples/objects/` at the workspace root.
//!
//! `cargo run -p dexgrasp-mesh --example write_objects [DIR]`

fn main() -> std::io::Result<()> {
    let dir = std::env::args_os().nth(1).map(std::path::PathBuf::from).unwrap_or_else(|| {
        std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../examples/objects")
    });
    dexgrasp_mesh::examples::write_examples(&dir)?;
    println!("wrote the example objects to {}", dir.display());
    Ok(())
}
