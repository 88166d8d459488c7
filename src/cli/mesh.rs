//! `rankine mesh CACHE_DIR|"PATTERN_{}.ply" -o OUT [...]`

use rankine::meshing::{self, Format, Input, MeshJob};
use rankine::pipeline::{KernelShape, MeshOptions};
use rankine::stop::StopToken;
use rankine::surface::SurfaceParams;
use std::path::PathBuf;

/// `--format`: [`Format`] as a command-line value.
#[derive(Clone, Copy, Debug, clap::ValueEnum)]
enum FormatArg {
    /// Binary little-endian PLY.
    Ply,
    /// Wavefront OBJ.
    Obj,
}

impl From<FormatArg> for Format {
    fn from(f: FormatArg) -> Self {
        match f {
            FormatArg::Ply => Format::Ply,
            FormatArg::Obj => Format::Obj,
        }
    }
}

/// `--kernel`: [`Kernel`] as a command-line value.
#[derive(Clone, Copy, Debug, clap::ValueEnum)]
enum KernelArg {
    /// Yu & Turk 2013 anisotropic kernels.
    Anisotropic,
    /// Isotropic spheres.
    Isotropic,
}

impl From<KernelArg> for KernelShape {
    fn from(k: KernelArg) -> Self {
        match k {
            KernelArg::Anisotropic => KernelShape::Anisotropic,
            KernelArg::Isotropic => KernelShape::Isotropic,
        }
    }
}

#[derive(clap::Args, Debug)]
pub struct Args {
    /// A rankine cache folder, or a point-cloud file pattern with {} for the frame number (.ply,
    /// .vtk, .bgeo or .bgeo.gz).
    input: String,
    /// Output folder for fluid_NNNN.ply|obj.
    #[arg(short, long)]
    output: PathBuf,
    /// Mesh format.
    #[arg(long, value_enum, default_value_t = FormatArg::Ply)]
    format: FormatArg,
    /// Inclusive frame range A..B (or a single frame N).
    #[arg(long, value_parser = parse_frames)]
    frames: Option<(u64, u64)>,
    /// Kernel.
    #[arg(long, value_enum, default_value_t = KernelArg::Anisotropic)]
    kernel: KernelArg,
    /// Particle radius (m); required for PLY patterns, read from the cache otherwise.
    #[arg(long)]
    particle_radius: Option<f64>,
    /// Marching-cubes cube size in particle radii.
    #[arg(long, default_value_t = SurfaceParams::default().cube_size)]
    cube_size: f64,
    /// Smoothing length in particle radii (kernel support = 2x).
    #[arg(long, default_value_t = SurfaceParams::default().smoothing_length)]
    smoothing_length: f64,
    /// Iso value (default: calibrated so that a flat surface lies where the fluid ends).
    #[arg(long)]
    iso: Option<f64>,
    /// Write vertex normals (from the field gradient).
    #[arg(long)]
    normals: bool,
    /// Taubin smoothing iterations.
    #[arg(long, default_value_t = 0)]
    smoothing_iterations: usize,
    /// Remove connected components with fewer triangles than this.
    #[arg(long, default_value_t = 0)]
    min_component_triangles: usize,
    /// Leave out the vertex attributes (velocity_x/y/z and speed in m/s, vorticity in 1/s,
    /// interpolated from the particles) that PLY meshes carry by default.
    #[arg(long)]
    no_attributes: bool,
    /// Rewrite meshes that already exist.
    #[arg(long)]
    force: bool,
    #[command(flatten)]
    common: super::Common,
}

pub(crate) fn parse_frames(s: &str) -> Result<(u64, u64), String> {
    let bad = || format!("`{s}` is not a frame range: use A..B (inclusive) or N");
    match s.split_once("..") {
        Some((a, b)) => {
            let (a, b) = (
                a.trim().parse().map_err(|_| bad())?,
                b.trim().parse().map_err(|_| bad())?,
            );
            if a > b {
                return Err(format!("frame range {s} is empty (start after end)"));
            }
            Ok((a, b))
        }
        None => s.trim().parse().map(|n| (n, n)).map_err(|_| bad()),
    }
}

pub fn run(args: Args, stop: &StopToken) -> anyhow::Result<()> {
    super::in_pool(args.common.threads, move || run_in_pool(args, stop))
}

fn run_in_pool(args: Args, stop: &StopToken) -> anyhow::Result<()> {
    let job = MeshJob {
        input: Input::parse(&args.input)?,
        output: args.output.clone(),
        format: args.format.into(),
        frames: args.frames,
        params: MeshOptions {
            format: args.format.into(),
            kernel: args.kernel.into(),
            smoothing_length: args.smoothing_length,
            cube_size: args.cube_size,
            iso: args.iso,
            normals: args.normals,
            smoothing_iterations: args.smoothing_iterations,
            min_component_triangles: args.min_component_triangles,
            attributes: !args.no_attributes,
        }
        .params(args.particle_radius.unwrap_or(0.0)),
        force: args.force,
    };
    mesh_job(&job, args.common.quiet, stop)
}

/// Runs a meshing job with a progress bar and a summary line (shared with `rankine run`).
pub fn mesh_job(job: &MeshJob, quiet: bool, stop: &StopToken) -> anyhow::Result<()> {
    let bar = super::progress_bar(
        quiet,
        0,
        "{bar:30.green/blue} mesh {pos}/{len}  {msg}  [{elapsed_precise} < {eta_precise}]",
    );
    let s = meshing::run(job, stop, &mut |p| {
        bar.set_length(p.total as u64);
        bar.set_position(p.done as u64);
        bar.set_message(if p.skipped {
            format!("frame {} is current, skipped", p.frame)
        } else {
            format!("frame {}: {} triangles", p.frame, p.triangles)
        });
    })?;
    bar.finish_and_clear();
    println!(
        "{}: {} meshes written ({} replacing stale ones), {} skipped (current), {} deleted (no source frame), {} triangles, {:.2} s (kernels {:.2} s, field {:.2} s, contour {:.2} s, attributes and cleanup {:.2} s), iso {:.3}, r {} m{}",
        job.output.display(),
        s.written,
        s.stale,
        s.skipped,
        s.deleted,
        s.triangles,
        s.wall.as_secs_f64(),
        s.stages.kernels.as_secs_f64(),
        s.stages.field.as_secs_f64(),
        s.stages.contour.as_secs_f64(),
        s.stages.post.as_secs_f64(),
        s.iso,
        s.particle_radius,
        if s.solids > 0 {
            format!(", {} solid meshes and their poses in solids/", s.solids)
        } else {
            String::new()
        }
    );
    Ok(())
}
