//! One module per subcommand.

pub mod coordinator;
pub mod export;
pub mod grasps;
pub mod hand;
pub mod inspect;
pub mod status;
pub mod submit;
pub mod synth;
pub mod validate;
pub mod worker;

/// Loads an object for a subcommand; the error names the file when the loader's message does
/// not already (e.g. a NaN coordinate deep inside a mesh).
pub(crate) fn load_object(
    path: &std::path::Path,
    opts: &dexgrasp_mesh::LoadOptions,
) -> anyhow::Result<dexgrasp_mesh::LoadedObject> {
    dexgrasp_mesh::load_object(path, opts).map_err(|err| {
        let message = err.to_string();
        let shown = path.display().to_string();
        if message.contains(&shown) {
            anyhow::Error::new(err)
        } else {
            anyhow::Error::new(err).context(shown)
        }
    })
}
