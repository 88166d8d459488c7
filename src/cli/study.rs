//! `rankine study STUDY.toml [-o DIR] [--variant NAME] [--charts-only] [--force] [--threads N]`

use anyhow::Context;
use rankine::stop::StopToken;
use rankine::study::{self, Event, StudyOptions};
use std::path::PathBuf;

#[derive(clap::Args, Debug)]
pub struct Args {
    /// Study file (pipelines/studies/*.toml, see docs/study.md).
    study: PathBuf,
    /// Output folder (default: the study's `output`, or out/studies/<name>).
    #[arg(short, long)]
    output: Option<PathBuf>,
    /// Simulate only this variant and draw no charts (one task of a farm's job array).
    #[arg(long, conflicts_with = "charts_only")]
    variant: Option<String>,
    /// Simulate nothing: measure the variants' caches and draw the charts.
    #[arg(long)]
    charts_only: bool,
    /// Start every variant over (deletes their caches).
    #[arg(long)]
    force: bool,
    #[command(flatten)]
    common: super::Common,
}

pub fn run(args: Args, stop: &StopToken) -> anyhow::Result<()> {
    super::in_pool(args.common.threads, move || run_in_pool(args, stop))
}

fn run_in_pool(args: Args, stop: &StopToken) -> anyhow::Result<()> {
    let spec = study::load(&args.study)?;
    let out = args.output.clone().unwrap_or_else(|| spec.output_dir());
    if !args.charts_only {
        // Every VDB solid a variant will load is read first in a capped child (vdb_probe).
        for v in &spec.variants {
            if args.variant.as_ref().is_none_or(|only| only == &v.name) {
                super::vdb_probe::check(&spec.variant_scene(v, &args.study)?, &args.study)?;
            }
        }
    }
    let bar = super::progress_bar(
        args.common.quiet,
        0,
        "{prefix:>16} {bar:30.cyan/blue} frame {pos}/{len}  {msg}",
    );
    let opts = StudyOptions {
        only: args.variant.clone(),
        charts_only: args.charts_only,
        force: args.force,
        stop: stop.clone(),
    };
    let report = study::run(&spec, &args.study, &out, &opts, &mut |e| match e {
        Event::Start {
            variant,
            scene,
            dir,
        } => {
            bar.set_prefix(variant.name.clone());
            bar.set_length(scene.last_frame());
            bar.set_position(0);
            bar.println(format!(
                "variant {}: simulating into {}",
                variant.name,
                dir.display()
            ));
        }
        Event::Frame(p) => {
            bar.set_position(p.frame);
            bar.set_message(format!("t = {:.2} s, {} particles", p.time, p.particles));
        }
        Event::Done {
            variant,
            skipped,
            unstable,
        } => match (unstable, skipped) {
            (Some(m), _) => {
                bar.println(format!("variant {}: UNSTABLE, recorded: {m}", variant.name))
            }
            (None, true) => bar.println(format!("variant {}: already complete", variant.name)),
            (None, false) => bar.println(format!("variant {}: done", variant.name)),
        },
    });
    bar.finish_and_clear();
    let report = report.with_context(|| format!("study {}", args.study.display()))?;
    for n in &report.notes {
        println!("note: {n}");
    }
    if let Some(t) = &report.table {
        println!("{}: {} variants", t.display(), report.variants);
    }
    if !report.unstable.is_empty() {
        println!(
            "unstable variants (recorded in study.csv): {}",
            report.unstable.join(", ")
        );
    }
    for c in &report.charts {
        println!("chart: {}", c.display());
    }
    Ok(())
}
