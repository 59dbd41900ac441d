//! `dexgrasp`: the one binary users run. Each subcommand lives in its own file under `cmd/`.

use clap::{Parser, Subcommand, ValueEnum};

mod cmd;

/// dexgrasp: a data engine for part-aware dexterous grasps.
#[derive(Debug, Parser)]
#[command(name = "dexgrasp", version, about, long_about = None)]
struct Cli {
    /// Log format on stderr.
    #[arg(long, global = true, value_enum, default_value_t = LogFormat::Human, env = "DEXGRASP_LOG_FORMAT")]
    log_format: LogFormat,

    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Clone, Copy, ValueEnum)]
enum LogFormat {
    Human,
    Json,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Load and prepare an object; print what was found as JSON.
    Inspect(cmd::inspect::Args),
    /// Describe the hand model or run its forward kinematics.
    Hand(cmd::hand::Args),
    /// Synthesize candidate grasps for one part and style.
    Synth(cmd::synth::Args),
    /// Validate candidate grasps physically; write metrics and captions.
    Validate(cmd::validate::Args),
    /// Find an object's stable poses on a table and render RGB-D views and point clouds of them.
    Tabletop(cmd::tabletop::Args),
    /// Time synthesis and validation on the built-in example objects.
    Bench(cmd::bench::Args),
    /// Run the coordinator (scheduler, worker gRPC, REST API).
    Coordinator(cmd::coordinator::Args),
    /// Run a stateless worker that leases jobs from a coordinator.
    Worker(cmd::worker::Args),
    /// Submit an object batch to a coordinator.
    Submit(cmd::submit::Args),
    /// Show a batch's progress.
    Status(cmd::status::Args),
    /// Query grasps (JSON Lines on stdout).
    Grasps(cmd::grasps::Args),
    /// Export a filtered selection of grasps to a JSON Lines file.
    Export(cmd::export::Args),
}

fn main() -> std::process::ExitCode {
    let cli = Cli::parse();
    init_logging(cli.log_format);
    let result = match cli.command {
        Command::Inspect(args) => cmd::inspect::run(args),
        Command::Hand(args) => cmd::hand::run(args),
        Command::Synth(args) => cmd::synth::run(args),
        Command::Validate(args) => cmd::validate::run(args),
        Command::Tabletop(args) => cmd::tabletop::run(args),
        Command::Bench(args) => cmd::bench::run(args),
        Command::Coordinator(args) => cmd::coordinator::run(args),
        Command::Worker(args) => cmd::worker::run(args),
        Command::Submit(args) => cmd::submit::run(args),
        Command::Status(args) => cmd::status::run(args),
        Command::Grasps(args) => cmd::grasps::run(args),
        Command::Export(args) => cmd::export::run(args),
    };
    match result {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(err) => {
            // One line for the error chain; hints are part of the typed errors' messages.
            eprintln!("error: {err:#}");
            std::process::ExitCode::FAILURE
        }
    }
}

fn init_logging(format: LogFormat) {
    use tracing_subscriber::EnvFilter;
    let filter = EnvFilter::try_from_env("DEXGRASP_LOG").unwrap_or_else(|_| EnvFilter::new("warn"));
    let builder = tracing_subscriber::fmt().with_env_filter(filter).with_writer(std::io::stderr);
    match format {
        LogFormat::Human => builder.init(),
        LogFormat::Json => builder.json().init(),
    }
}
