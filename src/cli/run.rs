//! `rankine run [PIPELINE.toml]`: simulate, then whitewater (when the pipeline has a
//! `[whitewater]` table), then mesh. Without an argument it runs the built-in
//! default shot into ./out/default/.

use anyhow::Context;
use rankine::meshing::{Input, MeshJob};
use rankine::pipeline::{self, Pipeline};
use rankine::simulate::{self, Mode};
use rankine::stop::StopToken;
use std::path::{Path, PathBuf};

#[derive(clap::Args, Debug)]
pub struct Args {
    /// Pipeline file (pipelines/*.toml); the built-in default shot when omitted.
    pipeline: Option<PathBuf>,
    /// Delete the shot's cache and meshes and start over.
    #[arg(long)]
    force: bool,
    #[command(flatten)]
    common: super::Common,
}

pub fn run(args: Args, stop: &StopToken) -> anyhow::Result<()> {
    super::in_pool(args.common.threads, move || run_in_pool(args, stop))
}

fn run_in_pool(args: Args, stop: &StopToken) -> anyhow::Result<()> {
    let (pipe, scene, scene_path) = match &args.pipeline {
        Some(p) => {
            let pipe = Pipeline::load(p)?;
            let scene_path = p.parent().unwrap_or(Path::new(".")).join(&pipe.scene);
            let scene = rankine::scene::load(&scene_path)?;
            (pipe, scene, scene_path)
        }
        None => {
            let pipe = Pipeline::parse(
                pipeline::DEFAULT_PIPELINE,
                Path::new("pipelines/default.toml (built in)"),
            )?;
            let scene_path = PathBuf::from("scenes/default_shot.toml (built in)");
            let mut scene = rankine::scene::parse(pipeline::DEFAULT_SCENE, &scene_path)?;
            scene.name = "default_shot".into();
            (pipe, scene, scene_path)
        }
    };
    super::vdb_probe::check(&scene, &scene_path)?;
    // The Blender program is found before any stage runs, not after hours of simulation.
    let mut pipe = pipe;
    if let Some(b) = &mut pipe.blender {
        b.program = super::farm::program(&b.program).with_context(|| {
            format!(
                "field `blender.program` = {} of the pipeline",
                b.program.display()
            )
        })?;
    }
    if let Some(w) = &pipe.whitewater {
        w.validate()
            .map_err(anyhow::Error::msg)
            .context("the pipeline's [whitewater] table")?;
    }
    let cache = pipe.output.join("cache");
    let meshes = pipe.output.join("meshes");
    let mode = if args.force {
        Mode::Force
    } else {
        Mode::Resume
    };
    println!("shot {}: simulating into {}", scene.name, cache.display());
    let bar = if args.common.quiet {
        indicatif::ProgressBar::hidden()
    } else {
        indicatif::ProgressBar::new(scene.last_frame())
    };
    let s = simulate::run(&scene, &scene_path, &cache, mode, stop, &mut |p| {
        bar.set_position(p.frame);
        bar.set_message(format!("t = {:.2} s", p.time));
    })
    .with_context(|| format!("simulating {}", scene_path.display()))?;
    bar.finish_and_clear();
    println!(
        "{}: frames 0..={} ({} steps this run, {:.1} s)",
        cache.display(),
        s.last_frame,
        s.steps,
        s.wall.as_secs_f64()
    );
    if let Some(params) = &pipe.whitewater {
        let ww = rankine::whitewater::WhitewaterJob {
            cache: cache.clone(),
            output: pipe.output.clone(),
            frames: None,
            force: args.force,
            params: params.clone(),
        };
        super::whitewater::whitewater_job(&ww, args.common.quiet, stop)?;
    }
    let job = MeshJob {
        input: Input::Cache(cache),
        output: meshes,
        format: pipe.mesh.format,
        frames: None,
        params: pipe.mesh.params(0.0),
        force: args.force,
    };
    super::mesh::mesh_job(&job, args.common.quiet, stop)?;
    let Some(b) = &pipe.blender else {
        println!("import into Blender: blender -b --python pipelines/blender/import_fluid.py -- {} shot.blend", job.output.display());
        return Ok(());
    };
    println!("assembling in Blender ({})", b.program.display());
    let done = pipeline::assemble(
        &pipe.output,
        &scene.name,
        &job.output,
        b,
        pipe.preview.as_ref(),
    )?;
    println!("{}: written", done.blend.display());
    for extra in [&done.alembic, &done.contact_sheet].into_iter().flatten() {
        println!("{}: written", extra.display());
    }
    Ok(())
}
