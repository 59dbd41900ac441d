//! `dexgrasp worker` (placeholder until its issue lands; it refuses to run rather than pretend).

/// Arguments of `dexgrasp worker`.
#[derive(Debug, clap::Args)]
pub struct Args {}

/// Runs the subcommand.
pub fn run(_args: Args) -> anyhow::Result<()> {
    anyhow::bail!("`dexgrasp worker` is not available in this build yet")
}
