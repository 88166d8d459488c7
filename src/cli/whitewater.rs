//! `rankine whitewater CACHE -o OUT [--frames A..B] [--config FILE] [--force]`

use anyhow::Context;
use rankine::stop::StopToken;
use rankine::whitewater::{self, WhitewaterJob, WhitewaterParams};
use std::path::{Path, PathBuf};

#[derive(clap::Args, Debug)]
pub struct Args {
    /// A rankine frame cache (the folder `rankine simulate -o` wrote).
    cache: PathBuf,
    /// Output folder: the stage writes OUT/whitewater/ww_NNNN.ply and OUT/whitewater/stats.csv.
    #[arg(short, long)]
    output: PathBuf,
    /// Inclusive frame range A..B (or a single frame N); frames before A must have been computed.
    #[arg(long, value_parser = super::mesh::parse_frames)]
    frames: Option<(u64, u64)>,
    /// A TOML file with a `[whitewater]` table (a pipeline file will do); defaults otherwise.
    #[arg(long)]
    config: Option<PathBuf>,
    /// Recompute the frames of the range even when they are current.
    #[arg(long)]
    force: bool,
    #[command(flatten)]
    common: super::Common,
}

/// The `[whitewater]` table of a TOML file (defaults when it has none).
pub fn read_config(path: &Path) -> anyhow::Result<WhitewaterParams> {
    #[derive(serde::Deserialize)]
    struct File {
        #[serde(default)]
        whitewater: Option<toml::Value>,
    }
    let text =
        std::fs::read_to_string(path).with_context(|| format!("cannot read {}", path.display()))?;
    let file: File =
        toml::from_str(&text).with_context(|| format!("{} is not valid TOML", path.display()))?;
    let Some(table) = file.whitewater else {
        return Ok(WhitewaterParams::default());
    };
    let params: WhitewaterParams = table
        .try_into()
        .with_context(|| format!("{}: the [whitewater] table is invalid", path.display()))?;
    params
        .validate()
        .map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))?;
    Ok(params)
}

pub fn run(args: Args, stop: &StopToken) -> anyhow::Result<()> {
    super::in_pool(args.common.threads, move || run_in_pool(args, stop))
}

fn run_in_pool(args: Args, stop: &StopToken) -> anyhow::Result<()> {
    let params = match &args.config {
        Some(p) => read_config(p)?,
        None => WhitewaterParams::default(),
    };
    let job = WhitewaterJob {
        cache: args.cache,
        output: args.output,
        frames: args.frames,
        force: args.force,
        params,
    };
    whitewater_job(&job, args.common.quiet, stop)
}

/// Runs the stage with a progress bar and a summary line (shared with `rankine run`).
pub fn whitewater_job(job: &WhitewaterJob, quiet: bool, stop: &StopToken) -> anyhow::Result<()> {
    let bar = super::progress_bar(
        quiet,
        0,
        "{bar:30.cyan/blue} whitewater {pos}/{len}  {msg}  [{elapsed_precise} < {eta_precise}]",
    );
    let s = whitewater::run(job, stop, &mut |p| {
        bar.set_length(p.total as u64);
        bar.set_position(p.done as u64);
        bar.set_message(format!(
            "frame {}: {} diffuse particles",
            p.frame, p.particles
        ));
    })
    .with_context(|| format!("whitewater of {}", job.cache.display()))?;
    bar.finish_and_clear();
    println!(
        "{}: {} whitewater frames written, {} skipped (current), last frame {} spray, {} foam, {} bubbles, peak {} particles, {:.1} s",
        job.dir().display(),
        s.written,
        s.skipped,
        s.last_counts[0],
        s.last_counts[1],
        s.last_counts[2],
        s.peak,
        s.wall
    );
    Ok(())
}
