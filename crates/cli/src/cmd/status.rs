//! `dexgrasp status` (placeholder until its issue lands; it refuses to run rather than pretend).

/// Arguments of `dexgrasp status`.
#[derive(Debug, clap::Args)]
pub struct Args {}

/// Runs the subcommand.
pub fn run(_args: Args) -> anyhow::Result<()> {
    anyhow::bail!("`dexgrasp status` is not available in this build yet")
}
