//! Command-line parsing and dispatch; one module per subcommand.

mod mesh;
mod run;
mod simulate;
mod study;

use clap::{Parser, Subcommand};
use std::process::ExitCode;

/// rankine: offline production pipeline for turbulent SPH liquids.
#[derive(Parser, Debug)]
#[command(name = "rankine", version, about, long_about = None)]
struct Cli {
    /// Log level (error, warn, info, debug, trace); RUST_LOG overrides it.
    #[arg(long, global = true, default_value = "info")]
    log: String,
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Simulate a scene into a frame cache (DIR/frames/frame_NNNN.ply, DIR/stats.csv).
    Simulate(simulate::Args),
    /// Mesh particle frames (a cache or a PLY sequence) into OUT/fluid_NNNN.ply|obj.
    Mesh(mesh::Args),
    /// Simulate then mesh a shot (the built-in default shot without an argument).
    Run(run::Args),
    /// Run a study's variants, write study.csv and its charts (PNG and SVG).
    Study(study::Args),
}

/// Parses the arguments, runs the command, prints errors with their causes.
pub fn main() -> ExitCode {
    let cli = Cli::parse();
    env_logger::Builder::from_env(env_logger::Env::default().default_filter_or(&cli.log))
        .format_timestamp(None)
        .format_target(false)
        .init();
    let result = match cli.command {
        Command::Simulate(args) => simulate::run(args),
        Command::Mesh(args) => mesh::run(args),
        Command::Run(args) => run::run(args),
        Command::Study(args) => study::run(args),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e}");
            for cause in e.chain().skip(1) {
                eprintln!("  caused by: {cause}");
            }
            ExitCode::FAILURE
        }
    }
}

/// Sets the global thread count (0 = all cores).
fn init_threads(threads: usize) -> anyhow::Result<()> {
    if threads > 0 {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build_global()?;
    }
    Ok(())
}
