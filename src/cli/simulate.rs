//! `rankine simulate SCENE.toml -o DIR [--end-time S] [--resolution F] [--threads N] [--resume]
//! [--force]`

use anyhow::Context;
use rankine::simulate::{self, Mode};
use rankine::stop::StopToken;
use std::path::PathBuf;
use std::time::Instant;

#[derive(clap::Args, Debug)]
pub struct Args {
    /// Scene file (TOML, see scenes/README.md).
    scene: PathBuf,
    /// Output cache folder.
    #[arg(short, long)]
    output: PathBuf,
    /// Override the scene's output.end_time (s).
    #[arg(long)]
    end_time: Option<f64>,
    /// Resolution factor: divides the scene's particle radius (about factor^3 times the
    /// particles). 1 is the scene's preview size; the paper's scenes need 2 to 4.
    #[arg(long, default_value_t = 1.0)]
    resolution: f64,
    /// Continue an existing cache from its last complete frame.
    #[arg(long, conflicts_with = "force")]
    resume: bool,
    /// Delete an existing cache in the output folder and start over.
    #[arg(long)]
    force: bool,
    #[command(flatten)]
    common: super::Common,
}

pub fn run(args: Args, stop: &StopToken) -> anyhow::Result<()> {
    super::in_pool(args.common.threads, move || run_in_pool(args, stop))
}

fn run_in_pool(args: Args, stop: &StopToken) -> anyhow::Result<()> {
    let scene = load_scene(&args)?;
    super::vdb_probe::check(&scene, &args.scene)?;
    let mode = if args.resume {
        Mode::Resume
    } else if args.force {
        Mode::Force
    } else {
        Mode::Fresh
    };
    log::info!(
        "simulating {} ({}) into {} on {} threads",
        args.scene.display(),
        scene.name,
        args.output.display(),
        rayon::current_num_threads()
    );
    let frames = scene.last_frame();
    let bar = super::progress_bar(
        args.common.quiet,
        frames,
        "{bar:30.cyan/blue} frame {pos}/{len}  t={msg}  [{elapsed_precise} < {eta_precise}]",
    );
    let started = Instant::now();
    let mut steps_total = 0u64;
    let result = simulate::run(&scene, &args.scene, &args.output, mode, stop, &mut |p| {
        steps_total += p.steps;
        let rate = steps_total as f64 / started.elapsed().as_secs_f64().max(1e-9);
        bar.set_position(p.frame);
        bar.set_message(format!(
            "{:.3} s  {:.1} steps/s  {} particles  max rho err {:.2} %",
            p.time,
            rate,
            p.particles,
            100.0 * p.max_density_error
        ));
    });
    bar.finish_and_clear();
    let s = result.with_context(|| format!("simulating {}", args.scene.display()))?;
    if s.already_complete {
        println!(
            "{}: already complete up to frame {} (t = {} s); nothing to do",
            s.dir.display(),
            s.last_frame,
            scene.output.end_time
        );
        return Ok(());
    }
    print_summary(&s);
    Ok(())
}

/// The scene file with the command line's `--end-time` and `--resolution` applied (and
/// validated again at the new resolution).
fn load_scene(args: &Args) -> anyhow::Result<rankine::Scene> {
    let mut scene = rankine::scene::load(&args.scene)?;
    if let Some(t) = args.end_time {
        anyhow::ensure!(
            t.is_finite() && t >= 0.0,
            "--end-time must be a non-negative number of seconds, got {t}"
        );
        scene.output.end_time = t;
        // The override is checked like the scene field it replaces (frame count, ...) before
        // anything is recorded.
        rankine::scene::revalidate(&scene, &args.scene)
            .with_context(|| format!("with --end-time {t} (output.end_time)"))?;
    }
    anyhow::ensure!(
        args.resolution.is_finite() && args.resolution > 0.0 && args.resolution <= 16.0,
        "--resolution must lie in (0, 16], got {}",
        args.resolution
    );
    if args.resolution != 1.0 {
        scene = scene.with_resolution(args.resolution);
        rankine::scene::revalidate(&scene, &args.scene).with_context(|| {
            format!(
                "at --resolution {} (particle radius {} m)",
                args.resolution, scene.particle_radius
            )
        })?;
        log::info!(
            "resolution x{}: particle radius {} m",
            args.resolution,
            scene.particle_radius
        );
    }
    Ok(scene)
}

/// Prints what the run did (and logs its stage times).
fn print_summary(s: &simulate::Summary) {
    let ns = s.step_wall.as_secs_f64() * 1e9 / (s.particle_steps.max(1) as f64);
    println!(
        "{}: frames {}..={} ({} steps, {:.1} s wall, {:.0} ns/particle-step, {} fluid + {} boundary particles, {} removed, {:.2} pressure iterations/step, density error avg {:.3} % max {:.3} %)",
        s.dir.display(),
        s.first_frame,
        s.last_frame,
        s.steps,
        s.wall.as_secs_f64(),
        ns,
        s.particles,
        s.boundary_particles,
        s.removed,
        s.mean_iterations,
        100.0 * s.avg_density_error,
        100.0 * s.max_density_error
    );
    if s.retaken > 0 {
        println!(
            "  {} steps taken again with a smaller time step (impact guard, solver.max_compression)",
            s.retaken
        );
    }
    if s.emitted + s.sunk + s.leak_corrections > 0 {
        println!(
            "  {} particles emitted, {} deleted by sinks, {} leak-guard corrections",
            s.emitted, s.sunk, s.leak_corrections
        );
    }
    let st = s.stages;
    log::info!(
        "stages: neighbours {:.2} s, turbulence {:.2} s, advection {:.2} s, pressure {:.2} s, integration {:.2} s",
        st.neighbors.as_secs_f64(),
        st.turbulence.as_secs_f64(),
        st.advection.as_secs_f64(),
        st.pressure.as_secs_f64(),
        st.integration.as_secs_f64()
    );
}
