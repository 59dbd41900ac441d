//! `dexgrasp grasps` (placeholder until its issue lands; it refuses to run rather than pretend).

/// Arguments of `dexgrasp grasps`.
#[derive(Debug, clap::Args)]
pub struct Args {}

/// Runs the subcommand.
pub fn run(_args: Args) -> anyhow::Result<()> {
    anyhow::bail!("`dexgrasp grasps` is not available in this build yet")
}
