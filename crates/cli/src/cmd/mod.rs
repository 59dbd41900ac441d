//! One module per subcommand.

pub mod bench;
pub mod coordinator;
pub mod export;
pub mod grasps;
pub mod hand;
pub mod inspect;
pub mod status;
pub mod submit;
pub mod synth;
pub mod tabletop;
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

/// The rayon pool of a subcommand's `--threads` (default: one thread per core).
pub(crate) fn thread_pool(threads: Option<usize>) -> anyhow::Result<rayon::ThreadPool> {
    let mut pool = rayon::ThreadPoolBuilder::new();
    if let Some(threads) = threads {
        if threads == 0 {
            anyhow::bail!("--threads must be at least 1 (or left out for one per core)");
        }
        pool = pool.num_threads(threads);
    }
    anyhow::Context::context(pool.build(), "starting the worker threads")
}

/// Reads a configuration file, TOML when its name ends in `.toml`, JSON otherwise; `what` names
/// the configuration in the error (e.g. "synthesis config").
pub(crate) fn read_config_file<T: serde::de::DeserializeOwned>(
    path: &std::path::Path,
    what: &str,
) -> anyhow::Result<T> {
    use anyhow::Context as _;
    let text = std::fs::read_to_string(path)
        .with_context(|| format!("cannot read {what} {}", path.display()))?;
    let is_toml = path.extension().is_some_and(|e| e.eq_ignore_ascii_case("toml"));
    if is_toml {
        toml::from_str(&text).with_context(|| format!("invalid TOML {what} {}", path.display()))
    } else {
        serde_json::from_str(&text)
            .with_context(|| format!("invalid JSON {what} {}", path.display()))
    }
}
