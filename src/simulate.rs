//! The simulation stage end to end: scene -> [`World`] -> frame cache, with resume.

use crate::cache::checkpoint::Checkpoint;
use crate::cache::stats::FrameStats;
use crate::cache::{CacheDir, CacheError};
use crate::lock::OutputLock;
use crate::scene::{Assets, Scene};
use crate::sim::{BuildError, StageTimes, StageWork, Unstable, World};
use crate::stop::StopToken;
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
    /// Steps the impact guard took again with a smaller time step (`solver.max_compression`).
    pub retaken: u64,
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
    /// Another process writes the output folder.
    #[error(transparent)]
    Lock(#[from] crate::lock::LockError),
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
    /// A stop was requested (the [`StopToken`] passed to [`run`]) and the run ended after a complete frame.
    #[error("stopped on request after frame {frame}; frames 0..={frame} are complete in {}. Continue with --resume", dir.display())]
    Stopped {
        /// Last frame written.
        frame: u64,
        /// Cache folder.
        dir: PathBuf,
    },
    /// Frame `frame` (or its stats or checkpoint) could not be written, e.g. the disk is full.
    #[error("could not write frame {frame}: {cause}\n  {}", kept_note(*frame, dir))]
    Write {
        /// Cause (names the file).
        cause: CacheError,
        /// Frame being written.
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
    stop: &StopToken,
    progress: &mut dyn FnMut(&FrameProgress),
) -> Result<Summary, SimulateError> {
    let wall = Instant::now();
    let _lock = OutputLock::exclusive(out)?;
    let cache = CacheDir::new(out);
    let mut inputs = vec![("the scene".to_string(), scene_path.to_path_buf())];
    for (label, path) in scene.asset_paths() {
        inputs.push((format!("asset `{label}`"), path));
    }
    cache.check_inputs_outside(&inputs)?;
    let build = |cause| SimulateError::Build {
        scene: scene_path.to_path_buf(),
        cause,
    };
    // The assets, the memory estimate and the world itself are checked before the cache is
    // touched: a scene that cannot be built must not cost a `--force` run the cache it replaces.
    let assets = Assets::load(scene).map_err(|e| build(e.into()))?;
    crate::sim::budget::check(scene, &assets).map_err(build)?;
    let mut world = World::with_assets(scene, &assets).map_err(build)?;
    let checkpoint = open_cache(&cache, scene, mode)?;
    // A run killed mid-write left its temporary file; no other writer holds the folder now, and
    // this run will write (a refusal above leaves the folder as it was, temporaries included).
    cache.remove_temporaries()?;
    cache.write_solid_meshes(&crate::sim::solids::render_mesh::all(scene, &world.bodies))?;
    let last_frame = scene.last_frame();
    let (first_frame, mut lines, mut solid_lines) =
        begin(&cache, scene, &mut world, checkpoint, last_frame)?;

    let mut summary = Summary::start(out, first_frame, last_frame, &world);
    let mut totals = Steps::default();
    let frame_dt = 1.0 / scene.output.fps;
    for frame in first_frame..=last_frame {
        let target = scene.frame_time(frame);
        let t0 = Instant::now();
        let steps = advance(&mut world, target, frame_dt)
            .map_err(|e| unstable(out, e, frame, frame - 1))?;
        let wall_frame = t0.elapsed();
        let mut row = measure(&mut world, frame).map_err(|e| unstable(out, e, frame, frame - 1))?;
        steps.fill(&mut row);
        row.time = target;
        row.wall_seconds = wall_frame.as_secs_f64();
        summary.step_wall += wall_frame;
        totals.add(&steps);
        lines.push(row.to_csv());
        write_frame(&cache, scene, &mut world, frame, &lines, &mut solid_lines)
            .map_err(written(out, frame))?;
        progress(&FrameProgress {
            frame,
            last_frame,
            time: target,
            steps: row.steps,
            wall: wall_frame,
            particles: world.particle_count(),
            max_density_error: row.max_density_error,
        });
        if frame < last_frame && stop.requested() {
            return Err(SimulateError::Stopped {
                frame,
                dir: out.to_path_buf(),
            });
        }
    }
    summary.finish(&totals, &world, wall.elapsed());
    Ok(summary)
}

/// Puts `world` where the run starts: restored from the checkpoint, or at frame 0 (written).
/// Returns the first frame to simulate and the stats.csv and solids.csv lines so far.
fn begin(
    cache: &CacheDir,
    scene: &Scene,
    world: &mut World,
    checkpoint: Option<Checkpoint>,
    last_frame: u64,
) -> Result<(u64, Vec<String>, Vec<String>), SimulateError> {
    let out = cache.root();
    match checkpoint {
        Some(ck) => {
            let lines = cache.read_stats(ck.frame)?;
            let solid_lines = cache.read_solids(ck.frame)?;
            let frame = ck.frame;
            if frame < last_frame {
                // A resumed run may extend the end time; record the scene as it is run now.
                cache.write_scene(scene)?;
            }
            world
                .restore(ck.state)
                .map_err(|e| unstable(out, e, frame + 1, frame))?;
            Ok((frame + 1, lines, solid_lines))
        }
        None => {
            cache.write_scene(scene)?;
            let mut row = measure(world, 0).map_err(|e| unstable(out, e, 0, 0))?;
            (row.avg_density_error, row.max_density_error) = world.density_error();
            let lines = vec![row.to_csv()];
            let mut solid_lines = Vec::new();
            write_frame(cache, scene, world, 0, &lines, &mut solid_lines)
                .map_err(written(out, 0))?;
            Ok((1, lines, solid_lines))
        }
    }
}

/// What is on disk after a failed write of `frame`, and how to continue.
fn kept_note(frame: u64, dir: &Path) -> String {
    if frame == 0 {
        format!(
            "Nothing was complete yet in {}. Fix the cause (e.g. free disk space) and run the same command again",
            dir.display()
        )
    } else {
        format!(
            "Frames 0..={} are complete in {} and stay valid. Fix the cause (e.g. free disk space), then rerun with --resume to continue from frame {frame}",
            frame - 1,
            dir.display()
        )
    }
}

/// The run went unstable at `frame`; frames up to `kept` are on disk in `out`.
fn unstable(out: &Path, cause: Unstable, frame: u64, kept: u64) -> SimulateError {
    SimulateError::Unstable {
        cause,
        frame,
        kept,
        dir: out.to_path_buf(),
    }
}

/// Maps a failure to write `frame` into `out` to the run's error.
fn written(out: &Path, frame: u64) -> impl Fn(FrameWriteError) -> SimulateError + '_ {
    move |e| match e {
        FrameWriteError::Cache(cause) => SimulateError::Write {
            cause,
            frame,
            dir: out.to_path_buf(),
        },
        FrameWriteError::Unstable(u) => unstable(out, u, frame, frame.saturating_sub(1)),
    }
}

/// The columns of a frame's stats row that describe the state at the frame time (not its steps):
/// particle counts, energies, vorticity, speed, particles inside solids.
fn measure(world: &mut World, frame: u64) -> Result<FrameStats, Unstable> {
    let max_speed = crate::sim::diagnostics::max_speed(&world.state().fluid.v);
    let inside_solids = world.inside_solids()?;
    let energy = world.frame_energy()?;
    let state = world.state();
    Ok(FrameStats {
        frame,
        particles: world.particle_count() as u64,
        kinetic_energy: world.kinetic_energy(),
        removed_particles: state.removed,
        max_speed,
        inside_solids,
        energy,
        leak_corrections: state.leak_corrections,
        emitted_particles: state.emitted,
        sunk_particles: state.sunk,
        ..Default::default()
    })
}

/// What the steps of one frame (or of a whole run) did.
#[derive(Default)]
struct Steps {
    steps: u64,
    particle_steps: u64,
    iterations: u64,
    divergence_iterations: u64,
    max_iterations: u32,
    /// Steps the impact guard took again.
    retaken: u64,
    /// Sum over steps of the measured average density error.
    avg_density_error_sum: f64,
    max_density_error: f64,
    dt_min: f64,
    dt_max: f64,
    /// The stages' kinetic energy changes, summed over the steps (J).
    work: StageWork,
}

/// Steps `world` to the frame time `target` (s). Steps land on it; what rounding leaves (far
/// below a step, of the frame interval `frame_dt`) is snapped, since IISPH must never take a
/// vanishing step (it corrects the density error in one step, so the pressure grows as 1/dt^2).
fn advance(world: &mut World, target: f64, frame_dt: f64) -> Result<Steps, Unstable> {
    let mut s = Steps {
        dt_min: f64::INFINITY,
        ..Default::default()
    };
    while target - world.time() > 1e-6 * frame_dt {
        let particles = world.particle_count() as u64;
        let rep = world.step(target - world.time())?;
        log::debug!(
            "t {:.6} dt {:.3e} iterations {} solver error avg {:.2e} max {:.2e}, measured avg {:.2e} max {:.2e}, retakes {}",
            world.time(),
            rep.dt,
            rep.solve.iterations,
            rep.solve.avg_error,
            rep.solve.max_error,
            rep.avg_density_error,
            rep.max_density_error,
            rep.retakes
        );
        s.steps += 1;
        s.particle_steps += particles;
        s.iterations += rep.solve.iterations as u64;
        s.divergence_iterations += rep.divergence.iterations as u64;
        s.max_iterations = s.max_iterations.max(rep.solve.iterations);
        s.retaken += u64::from(rep.retakes > 0);
        s.avg_density_error_sum += rep.avg_density_error;
        s.max_density_error = s.max_density_error.max(rep.max_density_error);
        s.dt_min = s.dt_min.min(rep.dt);
        s.dt_max = s.dt_max.max(rep.dt);
        s.work += rep.work;
    }
    world.snap_time(target);
    Ok(s)
}

impl Steps {
    /// The step columns of a frame's stats row.
    fn fill(&self, row: &mut FrameStats) {
        row.steps = self.steps;
        row.max_pressure_iterations = self.max_iterations;
        row.max_density_error = self.max_density_error;
        row.dt_max = self.dt_max;
        row.work = self.work;
        if self.steps > 0 {
            row.pressure_iterations = self.iterations as f64 / self.steps as f64;
            row.divergence_iterations = self.divergence_iterations as f64 / self.steps as f64;
            row.avg_density_error = self.avg_density_error_sum / self.steps as f64;
            row.dt_min = self.dt_min;
        }
    }

    /// Adds a frame's steps to the run's.
    fn add(&mut self, f: &Steps) {
        self.steps += f.steps;
        self.particle_steps += f.particle_steps;
        self.iterations += f.iterations;
        self.retaken += f.retaken;
        self.avg_density_error_sum += f.avg_density_error_sum;
        self.max_density_error = self.max_density_error.max(f.max_density_error);
    }
}

impl Summary {
    /// The summary of a run about to simulate `first_frame..=last_frame` into `out`.
    fn start(out: &Path, first_frame: u64, last_frame: u64, world: &World) -> Self {
        Summary {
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
            retaken: 0,
            mean_iterations: 0.0,
            avg_density_error: 0.0,
            max_density_error: 0.0,
            stages: StageTimes::default(),
            already_complete: first_frame > last_frame,
        }
    }

    /// Completes the summary with the run's step totals and the final state.
    fn finish(&mut self, totals: &Steps, world: &World, wall: Duration) {
        self.steps = totals.steps;
        self.particle_steps = totals.particle_steps;
        self.max_density_error = totals.max_density_error;
        self.retaken = totals.retaken;
        if totals.steps > 0 {
            self.mean_iterations = totals.iterations as f64 / totals.steps as f64;
            self.avg_density_error = totals.avg_density_error_sum / totals.steps as f64;
        }
        let state = world.state();
        self.particles = world.particle_count();
        self.removed = state.removed;
        self.emitted = state.emitted;
        self.sunk = state.sunk;
        self.leak_corrections = state.leak_corrections;
        self.stages = world.stage_times();
        self.wall = wall;
    }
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
        .write_checkpoint(Some(scene_fingerprint(scene)), frame, world.state())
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
        Mode::Force if populated => {
            cache.check_ours()?;
            cache.clear()?
        }
        Mode::Resume if populated => cache.check_ours()?,
        _ => {}
    }
    cache.create()?;
    if mode != Mode::Resume {
        return Ok(None);
    }
    // The checkpoint carries the fingerprint of the scene as the cache recorded it; the
    // comparison with the scene of today reads that scene as it ran (`scene_as_run`).
    let written = cache.read_scene_as_written()?;
    match &written {
        Some((recorded, generation)) => {
            let recorded = crate::cache::scene_as_run(recorded.clone(), *generation);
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
    // Without a checkpoint the run starts again from frame 0. That is a resume only when the
    // first run was killed before frame 1 completed (each frame is written before its
    // checkpoint): later frames without one (a deleted checkpoint.bin) may come from another
    // build, and recomputing them would replace them, so they are refused.
    let Some(ck) = cache.read_checkpoint()? else {
        let frames = cache.frames()?;
        if let Some(&last) = frames.iter().filter(|&&f| f > 0).max() {
            return Err(CacheError::Corrupt {
                path: cache.checkpoint_path(),
                message: format!(
                    "is missing, so the frames 1..={last} in this folder cannot be continued"
                ),
                fix: "put back this cache's checkpoint.bin, or run with --force to recompute every frame from frame 0 (it replaces them), or write to another output folder".into(),
            });
        }
        return Ok(None);
    };
    let fingerprint = scene_fingerprint(written.as_ref().map_or(scene, |(s, _)| s));
    if let Some(recorded) = ck.scene.filter(|&f| f != fingerprint) {
        return Err(CacheError::Corrupt {
            path: cache.checkpoint_path(),
            message: format!(
                "was written by a run of another scene (scene fingerprint {recorded:08x}, this cache's scene {fingerprint:08x})"
            ),
            fix: "put back this cache's own checkpoint.bin, or run with --force to start over".into(),
        });
    }
    let damaged = cache.damaged_up_to(ck.frame)?;
    if !damaged.is_empty() {
        return Err(CacheError::Damaged {
            dir: cache.root().to_path_buf(),
            frame: ck.frame,
            files: damaged.join("\n  "),
        });
    }
    Ok(Some(ck))
}

/// A description of how two scenes differ in anything but their end time and name.
/// The scene with what a resume may change left out (end time, name, its folder).
fn resumable_part(s: &Scene) -> Scene {
    let mut s = s.clone();
    s.output.end_time = 0.0;
    s.name.clear();
    s.base_dir = Default::default();
    s
}

/// CRC-32 of the scene as run, without what a resume may change: the checkpoint carries it, so
/// that a checkpoint from another scene's cache is refused by name.
pub fn scene_fingerprint(scene: &Scene) -> u32 {
    crc32fast::hash(resumable_part(scene).to_toml().as_bytes())
}

fn scene_difference(a: &Scene, b: &Scene) -> Option<String> {
    let (a, b) = (resumable_part(a), resumable_part(b));
    if a == b {
        return None;
    }
    let (ka, kb) = (a.turbulence.interval, b.turbulence.interval);
    if ka != kb && a.turbulence.give_back_interval() != b.turbulence.give_back_interval() {
        let show = |k: Option<u32>| k.map_or("unset".to_string(), |k| k.to_string());
        return Some(format!(
            "turbulence.interval: recorded {}, now {}, a give-back every {} against every {} steps (unset, it meant every step before 2026-12-24, and under induction = \"potential\" before 2026-12-25, and means every {} now): set turbulence.interval = {} under [turbulence] to resume this cache",
            show(ka),
            show(kb),
            a.turbulence.give_back_interval(),
            b.turbulence.give_back_interval(),
            crate::scene::DEFAULT_INTERVAL,
            a.turbulence.give_back_interval(),
        ));
    }
    let (ta, tb) = (a.to_toml(), b.to_toml());
    let first = ta.lines().zip(tb.lines()).find(|(x, y)| x != y);
    Some(match first {
        Some((x, y)) => format!("recorded `{x}`, now `{y}`"),
        None => "the number of fluid or boundary blocks differs".into(),
    })
}
