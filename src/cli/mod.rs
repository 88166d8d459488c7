//! Command-line parsing and dispatch; one module per subcommand.

mod farm;
mod mesh;
mod run;
mod simulate;
mod study;
mod vdb_probe;
mod whitewater;

use anyhow::Context;
use clap::{Parser, Subcommand};
use rankine::stop::StopToken;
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
    /// Spray, foam and bubbles from a frame cache into OUT/whitewater/ww_NNNN.ply.
    Whitewater(whitewater::Args),
    /// Simulate then mesh a shot (the built-in default shot without an argument).
    Run(run::Args),
    /// Run a study's variants, write study.csv and its charts (PNG and SVG).
    Study(study::Args),
    /// Submit a pipeline or a study to a render farm (Slurm), or report a farm run's progress.
    Farm(farm::Args),
    /// Read a VDB file in a memory-capped child process (used by simulate and run).
    #[command(hide = true)]
    ProbeVdb(vdb_probe::Args),
}

/// Parses the arguments, runs the command, prints errors with their causes.
pub fn main() -> ExitCode {
    let cli = Cli::parse();
    env_logger::Builder::from_env(env_logger::Env::default().default_filter_or(&cli.log))
        .format_timestamp(None)
        .format_target(false)
        .init();
    // SIGTERM (Slurm's preempt, requeue and cancel) and SIGINT finish the frame in progress and
    // stop cleanly; a second signal ends the process at once.
    let stop = StopToken::new();
    for sig in [signal_hook::consts::SIGTERM, signal_hook::consts::SIGINT] {
        let registered =
            signal_hook::flag::register_conditional_shutdown(sig, 128 + sig, stop.flag())
                .and_then(|_| signal_hook::flag::register(sig, stop.flag()));
        if let Err(e) = registered {
            log::warn!("cannot install the handler for signal {sig}: {e}");
        }
    }
    let result = match cli.command {
        Command::Simulate(args) => simulate::run(args, &stop),
        Command::Mesh(args) => mesh::run(args, &stop),
        Command::Whitewater(args) => whitewater::run(args, &stop),
        Command::Run(args) => run::run(args, &stop),
        Command::Study(args) => study::run(args, &stop),
        Command::Farm(args) => farm::run(args),
        Command::ProbeVdb(args) => vdb_probe::run(args),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e}");
            for cause in e.chain().skip(1) {
                eprintln!("  caused by: {cause}");
            }
            // A requested stop is not a success (a farm must not start the jobs that wait for
            // this one), and 128 + SIGTERM tells a scheduler the job was stopped, not broken.
            if stop.requested() {
                ExitCode::from(143)
            } else {
                ExitCode::FAILURE
            }
        }
    }
}

/// Options every command that runs work shares. (`--force` is each command's own: what it
/// deletes differs.)
#[derive(clap::Args, Debug)]
pub struct Common {
    /// Worker threads (0 = all cores). Simulated frames are identical for any count.
    #[arg(long, default_value_t = 0)]
    pub threads: usize,
    /// Hide the progress bars.
    #[arg(long)]
    pub quiet: bool,
}

/// Sets the global thread count (0 = all cores).
/// A progress bar of `len` steps drawn with the indicatif `template`, hidden under `--quiet`.
fn progress_bar(quiet: bool, len: u64, template: &str) -> indicatif::ProgressBar {
    let bar = if quiet {
        indicatif::ProgressBar::hidden()
    } else {
        indicatif::ProgressBar::new(len)
    };
    bar.set_style(indicatif::ProgressStyle::with_template(template).expect("valid template"));
    bar
}

/// Runs `op` on a worker thread of a pool of `threads` threads (0: one per core), so that every
/// parallel loop inside starts on the pool. From a thread outside the pool, each `par_iter` is
/// injected into the pool and the caller sleeps until it is done: a wake-up and a sleep of the
/// calling thread per loop, and one thread more than the pool has contending for the cores. On the
/// reference dam break (dozens of parallel loops per step) running the step loop inside the pool
/// cut the system time of a 0.3 s run on 2 threads from 0.49-0.65 s to 0.14-0.25 s, and the
/// wall time by a median 6 % on 2 threads and 24 % on 1 (BENCHMARKS.md, 2026-12-24). The loops
/// split their work by the pool's size either way, and the frames are `cmp`-identical.
fn in_pool<R: Send>(
    threads: usize,
    op: impl FnOnce() -> anyhow::Result<R> + Send,
) -> anyhow::Result<R> {
    anyhow::ensure!(
        threads <= 1024,
        "--threads {threads} is more than 1024; use 0 for one thread per core"
    );
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        // The command runs on a worker now, not on the main thread: give the workers the main
        // thread's usual 8 MiB of stack instead of the 2 MiB of a spawned thread (reserved,
        // not resident, until used).
        .stack_size(8 << 20)
        .build()
        .context("starting the worker threads")?;
    pool.install(op)
}
