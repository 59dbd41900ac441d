//! `dexgrasp coordinator` (placeholder until its issue lands; it refuses to run rather than pretend).

/// Arguments of `dexgrasp coordinator`.
#[derive(Debug, clap::Args)]
pub struct Args {}

/// Runs the subcommand.
pub fn run(_args: Args) -> anyhow::Result<()> {
    anyhow::bail!("`dexgrasp coordinator` is not available in this build yet")
}
