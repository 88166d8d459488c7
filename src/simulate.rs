//! The simulation stage end to end: scene -> [`World`] -> frame cache, with resume.

use crate::cache::checkpoint::Checkpoint;
use crate::cache::stats::FrameStats;
use crate::cache::{CacheDir, CacheError};
use crate::scene::{Assets, Scene};
use crate::sim::{BuildError, StageTimes, Unstable, World};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

/// How to treat an existing cache.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Mode {
    /// Refuse to touch an existing cache.
    #[default]
    Fresh,
    /// Continue from the checkpoint (start fresh if there is none).
    Resume,
    /// Delete the cache files and start over.
    Force,
}

/// Progress after each output frame.
#[derive(Clone, Copy, Debug)]
pub struct FrameProgress {
    /// Frame just written.
    pub frame: u64,
    /// Last frame of the run.
    pub last_frame: u64,
    /// Simulated time (s).
    pub time: f64,
    /// Steps in the frame.
    pub steps: u64,
    /// Wall time of the frame.
    pub wall: Duration,
    /// Fluid particles.
    pub particles: usize,
    /// Maximum measured compression in the frame (fraction).
    pub max_density_error: f64,
}

/// What a run did.
#[derive(Clone, Debug)]
pub struct Summary {
    /// Cache folder.
    pub dir: PathBuf,
    /// First frame computed in this run (frames before it came from the cache).
    pub first_frame: u64,
    /// Last frame in the cache.
    pub last_frame: u64,
    /// Steps in this run.
    pub steps: u64,
    /// Fluid-particle steps in this run (sum over steps of the particle count).
    pub particle_steps: u64,
    /// Wall time of the stepping (without setup and output).
    pub step_wall: Duration,
    /// Total wall time of this run.
    pub wall: Duration,
    /// Final particle count.
    pub particles: usize,
    /// Particles removed for leaving the domain.
    pub removed: u64,
    /// Boundary particles.
    pub boundary_particles: usize,
    /// Particles emitted by nozzles, deleted by sinks, and put back out of solids by the leak
    /// guard, over the whole cache.
    pub emitted: u64,
    /// See `emitted`.
    pub sunk: u64,
    /// See `emitted`.
    pub leak_corrections: u64,
    /// Mean pressure iterations per step.
    pub mean_iterations: f64,
    /// Mean and maximum measured compression over the run's steps (fractions).
    pub avg_density_error: f64,
    /// Maximum measured compression over the run's steps (fraction).
    pub max_density_error: f64,
    /// Per-stage wall times.
    pub stages: StageTimes,
    /// True when the cache was already complete.
    pub already_complete: bool,
}

/// Why a run stopped.
#[derive(Debug, thiserror::Error)]
pub enum SimulateError {
    /// Cache problem.
    #[error(transparent)]
    Cache(#[from] CacheError),
    /// Scene cannot be built.
    #[error("{}: {cause}", scene.display())]
    Build {
        /// Scene file.
        scene: PathBuf,
        /// Cause.
        cause: BuildError,
    },
    /// A stop was requested ([`crate::stop`]) and the run ended after a complete frame.
    #[error("stopped on request after frame {frame}; frames 0..={frame} are complete in {}. Continue with --resume", dir.display())]
    Stopped {
        /// Last frame written.
        frame: u64,
        /// Cache folder.
        dir: PathBuf,
    },
    /// The simulation became unstable.
    #[error("{cause}\n  while computing frame {frame}; frames 0..={kept} are kept in {} and stay valid. Fix the scene, then rerun with --force", dir.display())]
    Unstable {
        /// Cause.
        cause: Unstable,
        /// Frame being computed.
        frame: u64,
        /// Last good frame on disk.
        kept: u64,
        /// Cache folder.
        dir: PathBuf,
    },
}

/// Simulates `scene` (read from `scene_path`, used in messages) into the cache at `out`.
pub fn run(
    scene: &Scene,
    scene_path: &Path,
    out: &Path,
    mode: Mode,
    progress: &mut dyn FnMut(&FrameProgress),
) -> Result<Summary, SimulateError> {
    let wall = Instant::now();
    let cache = CacheDir::new(out);
    let checkpoint = open_cache(&cache, scene, mode)?;
    let mut world = Assets::load(scene)
        .map_err(BuildError::from)
        .and_then(|assets| World::with_assets(scene, &assets))
        .map_err(|cause| SimulateError::Build {
            scene: scene_path.to_path_buf(),
            cause,
        })?;
    let last_frame = scene.last_frame();
    let unstable = |cause, frame, kept| SimulateError::Unstable {
        cause,
        frame,
        kept,
        dir: out.to_path_buf(),
    };

    let mut solid_lines = Vec::new();
    let (first_frame, mut lines) = match checkpoint {
        Some(ck) => {
            let lines = cache.read_stats(ck.frame)?;
            solid_lines = cache.read_solids(ck.frame)?;
            let frame = ck.frame;
            if frame < last_frame {
                // A resumed run may extend the end time; record the scene as it is run now.
                cache.write_scene(scene)?;
            }
            world
                .restore(ck.state)
                .map_err(|e| unstable(e, frame + 1, frame))?;
            (frame + 1, lines)
        }
        None => {
            cache.write_scene(scene)?;
            let (avg, max) = world.density_error();
            let inside_solids = world.inside_solids().map_err(|e| unstable(e, 0, 0))?;
            let energy = world.frame_energy().map_err(|e| unstable(e, 0, 0))?;
            let row = FrameStats {
                energy,
                frame: 0,
                particles: world.particle_count() as u64,
                avg_density_error: avg,
                max_density_error: max,
                kinetic_energy: world.kinetic_energy(),
                inside_solids,
                ..Default::default()
            };
            let lines = vec![row.to_csv()];
            write_frame(&cache, scene, &mut world, 0, &lines, &mut solid_lines).map_err(
                |e| match e {
                    FrameWriteError::Cache(c) => SimulateError::Cache(c),
                    FrameWriteError::Unstable(u) => unstable(u, 0, 0),
                },
            )?;
            (1, lines)
        }
    };

    let mut summary = Summary {
        dir: out.to_path_buf(),
        first_frame,
        last_frame,
        steps: 0,
        particle_steps: 0,
        step_wall: Duration::ZERO,
        wall: Duration::ZERO,
        particles: world.particle_count(),
        removed: world.state().removed,
        boundary_particles: world.boundary.len(),
        emitted: 0,
        sunk: 0,
        leak_corrections: 0,
        mean_iterations: 0.0,
        avg_density_error: 0.0,
        max_density_error: 0.0,
        stages: StageTimes::default(),
        already_complete: first_frame > last_frame,
    };
    let mut iterations_total = 0u64;
    let mut density_sum = 0.0;
    let frame_dt = 1.0 / scene.output.fps;
    for frame in first_frame..=last_frame {
        let target = scene.frame_time(frame);
        let t0 = Instant::now();
        let mut row = FrameStats {
            frame,
            dt_min: f64::INFINITY,
            ..Default::default()
        };
        let mut its = 0u64;
        let mut div_its = 0u64;
        let mut avg_sum = 0.0;
        // Steps land on the frame time; what rounding leaves (far below a step) is snapped, since
        // IISPH must never take a vanishing step (it corrects the density error in one step, so
        // the pressure grows as 1/dt^2).
        while target - world.time() > 1e-6 * frame_dt {
            let particles = world.particle_count() as u64;
            let rep = world
                .step(target - world.time())
                .map_err(|e| unstable(e, frame, frame - 1))?;
            log::debug!(
                "t {:.6} dt {:.3e} iterations {} solver error avg {:.2e} max {:.2e}, measured avg {:.2e} max {:.2e}",
                world.time(),
                rep.dt,
                rep.solve.iterations,
                rep.solve.avg_error,
                rep.solve.max_error,
                rep.avg_density_error,
                rep.max_density_error
            );
            row.steps += 1;
            its += rep.solve.iterations as u64;
            div_its += rep.divergence.iterations as u64;
            row.max_pressure_iterations = row.max_pressure_iterations.max(rep.solve.iterations);
            avg_sum += rep.avg_density_error;
            row.max_density_error = row.max_density_error.max(rep.max_density_error);
            row.dt_min = row.dt_min.min(rep.dt);
            row.dt_max = row.dt_max.max(rep.dt);
            summary.particle_steps += particles;
        }
        world.snap_time(target);
        let wall_frame = t0.elapsed();
        summary.step_wall += wall_frame;
        summary.steps += row.steps;
        iterations_total += its;
        density_sum += avg_sum;
        summary.max_density_error = summary.max_density_error.max(row.max_density_error);
        if row.steps > 0 {
            row.pressure_iterations = its as f64 / row.steps as f64;
            row.divergence_iterations = div_its as f64 / row.steps as f64;
            row.avg_density_error = avg_sum / row.steps as f64;
        } else {
            row.dt_min = 0.0;
        }
        row.time = target;
        row.particles = world.particle_count() as u64;
        row.kinetic_energy = world.kinetic_energy();
        row.removed_particles = world.state().removed;
        row.wall_seconds = wall_frame.as_secs_f64();
        row.max_speed = crate::sim::diagnostics::max_speed(&world.state().fluid.v);
        row.inside_solids = world
            .inside_solids()
            .map_err(|e| unstable(e, frame, frame - 1))?;
        row.energy = world
            .frame_energy()
            .map_err(|e| unstable(e, frame, frame - 1))?;
        let state = world.state();
        row.leak_corrections = state.leak_corrections;
        row.emitted_particles = state.emitted;
        row.sunk_particles = state.sunk;
        lines.push(row.to_csv());
        write_frame(&cache, scene, &mut world, frame, &lines, &mut solid_lines).map_err(
            |e| match e {
                FrameWriteError::Cache(c) => SimulateError::Cache(c),
                FrameWriteError::Unstable(u) => unstable(u, frame, frame - 1),
            },
        )?;
        progress(&FrameProgress {
            frame,
            last_frame,
            time: target,
            steps: row.steps,
            wall: wall_frame,
            particles: world.particle_count(),
            max_density_error: row.max_density_error,
        });
        if frame < last_frame && crate::stop::requested() {
            return Err(SimulateError::Stopped {
                frame,
                dir: out.to_path_buf(),
            });
        }
    }
    if summary.steps > 0 {
        summary.mean_iterations = iterations_total as f64 / summary.steps as f64;
        summary.avg_density_error = density_sum / summary.steps as f64;
    }
    summary.particles = world.particle_count();
    summary.removed = world.state().removed;
    summary.emitted = world.state().emitted;
    summary.sunk = world.state().sunk;
    summary.leak_corrections = world.state().leak_corrections;
    summary.stages = world.stage_times();
    summary.wall = wall.elapsed();
    Ok(summary)
}

enum FrameWriteError {
    Cache(CacheError),
    Unstable(Unstable),
}

/// Frame file, then stats.csv (and solids.csv, with the poses of the moving solids appended to
/// `solids`), then the checkpoint: the checkpoint never points past a frame that is not on
/// disk.
fn write_frame(
    cache: &CacheDir,
    scene: &Scene,
    world: &mut World,
    frame: u64,
    lines: &[String],
    solids: &mut Vec<String>,
) -> Result<(), FrameWriteError> {
    let time = scene.frame_time(frame);
    {
        let fields = world.frame_fields().map_err(FrameWriteError::Unstable)?;
        cache
            .write_frame(frame, time, scene, &fields)
            .map_err(FrameWriteError::Cache)?;
    }
    cache.write_stats(lines).map_err(FrameWriteError::Cache)?;
    let poses = world.solid_poses();
    if !poses.is_empty() {
        for (k, pose) in poses {
            let q = glam::DQuat::from_mat3(&pose.matrix3).normalize();
            let t = pose.translation;
            solids.push(format!(
                "{frame},{time:.9},{k},{:.9e},{:.9e},{:.9e},{:.9e},{:.9e},{:.9e},{:.9e}",
                t.x, t.y, t.z, q.x, q.y, q.z, q.w
            ));
        }
        cache.write_solids(solids).map_err(FrameWriteError::Cache)?;
    }
    cache
        .write_checkpoint(&Checkpoint {
            frame,
            state: world.state().clone(),
        })
        .map_err(FrameWriteError::Cache)
}

/// Prepares the cache folder for `mode`; returns the checkpoint to resume from.
fn open_cache(
    cache: &CacheDir,
    scene: &Scene,
    mode: Mode,
) -> Result<Option<Checkpoint>, CacheError> {
    let populated = cache.is_populated()?;
    match mode {
        Mode::Fresh if populated => {
            return Err(CacheError::Exists {
                dir: cache.root().to_path_buf(),
            })
        }
        Mode::Force if populated => cache.clear()?,
        _ => {}
    }
    cache.create()?;
    if mode != Mode::Resume {
        return Ok(None);
    }
    match cache.read_scene()? {
        Some(recorded) => {
            if let Some(detail) = scene_difference(&recorded, scene) {
                return Err(CacheError::SceneChanged {
                    dir: cache.root().to_path_buf(),
                    detail,
                });
            }
            let before = cache.read_asset_fingerprints()?;
            let now = crate::cache::asset_fingerprints(scene);
            if let Some((label, _)) = before.iter().find(|b| !now.contains(b)) {
                return Err(CacheError::SceneChanged {
                    dir: cache.root().to_path_buf(),
                    detail: format!("the asset file `{label}` changed since the cache was written"),
                });
            }
        }
        // Frames or a checkpoint without the scene they came from: nothing proves that resuming
        // (or recomputing them) matches, so refuse rather than overwrite.
        None if populated => {
            return Err(CacheError::Corrupt {
                path: cache.scene_path(),
                message: "is missing, so the frames in this folder cannot be matched to the scene"
                    .into(),
                fix: "run with --force to start over, or write to another output folder".into(),
            })
        }
        None => {}
    }
    // Without a checkpoint (killed before the first frame completed) the same scene is simply
    // recomputed: its frames come out bit-identical to what is on disk.
    let Some(ck) = cache.read_checkpoint()? else {
        return Ok(None);
    };
    let frame_path = cache.frame_path(ck.frame);
    if !frame_path.exists() {
        return Err(CacheError::Corrupt {
            path: frame_path,
            message: format!(
                "the checkpoint is at frame {} but that frame is missing",
                ck.frame
            ),
            fix: "run with --force to start over".into(),
        });
    }
    Ok(Some(ck))
}

/// A description of how two scenes differ in anything but their end time and name.
fn scene_difference(a: &Scene, b: &Scene) -> Option<String> {
    let norm = |s: &Scene| {
        let mut s = s.clone();
        s.output.end_time = 0.0;
        s.name.clear();
        s.base_dir = Default::default();
        s
    };
    let (a, b) = (norm(a), norm(b));
    if a == b {
        return None;
    }
    let (ta, tb) = (a.to_toml(), b.to_toml());
    let first = ta.lines().zip(tb.lines()).find(|(x, y)| x != y);
    Some(match first {
        Some((x, y)) => format!("recorded `{x}`, now `{y}`"),
        None => "the number of fluid or boundary blocks differs".into(),
    })
}
