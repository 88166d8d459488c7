//! The surface stage end to end: particle frames (a rankine cache or any PLY sequence) -> meshes
//! `OUT/fluid_NNNN.ply|obj`, written atomically. A rerun skips the meshes that are current (made
//! from the same source frame with the same settings, as each mesh records: [`provenance`]),
//! remeshes the stale ones, and, over the whole folder, deletes the meshes whose source frame is
//! gone.

pub mod provenance;

use crate::cache::{self, CacheDir, CacheError};
use crate::io::{obj, ply};
use crate::lock::OutputLock;
use crate::stop::StopToken;
use crate::surface::attributes::ParticleFields;
use crate::surface::{self, SurfaceParams, SurfaceStats};
use provenance::MeshState;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

/// Output mesh format.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Deserialize, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Format {
    /// Binary little-endian PLY.
    Ply,
    /// Wavefront OBJ.
    Obj,
}

impl Format {
    /// File extension (also the `--format` value).
    pub fn ext(self) -> &'static str {
        match self {
            Format::Ply => "ply",
            Format::Obj => "obj",
        }
    }
}

/// Where the particle frames come from.
#[derive(Clone, Debug)]
pub enum Input {
    /// A rankine frame cache folder.
    Cache(PathBuf),
    /// A file pattern with `{}` standing for the frame number, e.g. `sim/fluid_{}.ply`.
    Pattern(String),
}

impl Input {
    /// A folder is a cache; anything with `{}` is a pattern.
    pub fn parse(s: &str) -> Result<Self, MeshError> {
        if s.contains("{}") {
            Ok(Input::Pattern(s.to_string()))
        } else if Path::new(s).join("frames").is_dir() {
            Ok(Input::Cache(PathBuf::from(s)))
        } else {
            Err(MeshError::Input {
                what: s.to_string(),
                message: "is neither a rankine cache folder (with frames/) nor a file pattern with `{}`".into(),
                fix: "pass the folder `rankine simulate -o` wrote, or a pattern like \"frames/particles_{}.ply\"".into(),
            })
        }
    }
}

/// A problem of the surface stage, naming what and how to fix it.
#[derive(Debug, thiserror::Error)]
pub enum MeshError {
    /// Another process writes the output folder (or an overlapping frame range of it).
    #[error(transparent)]
    Lock(#[from] crate::lock::LockError),
    /// Bad input.
    #[error("{what}: {message}. Fix: {fix}")]
    Input {
        /// File, folder or parameter.
        what: String,
        /// What is wrong.
        message: String,
        /// How to fix it.
        fix: String,
    },
    /// Reading a frame or the cache failed.
    #[error(transparent)]
    Cache(#[from] CacheError),
    /// A stop was requested (the [`StopToken`] passed to [`run`]) and the job ended between two meshes.
    #[error("stopped on request after {written} new meshes in {}; run the same command again to mesh the rest", output.display())]
    Stopped {
        /// Meshes written by this run.
        written: usize,
        /// Output folder.
        output: PathBuf,
    },
    /// Writing a mesh failed.
    #[error("{}: {source}", path.display())]
    Io {
        /// Output file.
        path: PathBuf,
        /// Cause.
        source: std::io::Error,
    },
}

/// One meshing job.
#[derive(Clone, Debug)]
pub struct MeshJob {
    /// Particle frames.
    pub input: Input,
    /// Output folder.
    pub output: PathBuf,
    /// Mesh format.
    pub format: Format,
    /// Inclusive frame range to mesh (all when `None`).
    pub frames: Option<(u64, u64)>,
    /// Reconstruction parameters; `particle_radius` <= 0 means "read it from the cache".
    pub params: SurfaceParams,
    /// Rewrite meshes that exist.
    pub force: bool,
}

impl MeshJob {
    /// Where the mesh of `frame` goes: `OUT/fluid_NNNN.ply` (or `.obj`).
    pub fn mesh_path(&self, frame: u64) -> PathBuf {
        self.output
            .join(format!("fluid_{frame:04}.{}", self.format.ext()))
    }
}

/// Progress after each frame.
#[derive(Clone, Copy, Debug)]
pub struct MeshProgress {
    /// Frame just handled.
    pub frame: u64,
    /// Frames handled so far and in all.
    pub done: usize,
    /// Frames to handle.
    pub total: usize,
    /// Triangles of the frame (0 when skipped).
    pub triangles: usize,
    /// Whether it was skipped (mesh already on disk).
    pub skipped: bool,
}

/// What a job did.
#[derive(Clone, Debug, Default)]
pub struct MeshSummary {
    /// Meshes written.
    pub written: usize,
    /// Meshes skipped because they are current (same source frame and settings).
    pub skipped: usize,
    /// Of the meshes written, those that replaced a stale mesh (another source frame or other
    /// settings).
    pub stale: usize,
    /// Meshes deleted because their frame has no source frame any more.
    pub deleted: usize,
    /// Triangles written.
    pub triangles: usize,
    /// Wall time.
    pub wall: Duration,
    /// Summed stage times.
    pub stages: SurfaceStats,
    /// Iso value used.
    pub iso: f64,
    /// Particle radius used (m).
    pub particle_radius: f64,
    /// Solid render meshes in the output's `solids/` folder (copied from the cache).
    pub solids: usize,
}

impl MeshSummary {
    /// Counts one written mesh of `triangles` triangles and its surface-stage statistics.
    fn add(&mut self, stats: &SurfaceStats, triangles: usize) {
        self.written += 1;
        self.triangles += triangles;
        let s = &mut self.stages;
        s.particles += stats.particles;
        s.blocks = s.blocks.max(stats.blocks);
        s.field_bytes = s.field_bytes.max(stats.field_bytes);
        s.kernels += stats.kernels;
        s.field += stats.field;
        s.contour += stats.contour;
        s.post += stats.post;
    }
}

/// Frame numbers and files of the input, sorted.
pub fn input_frames(input: &Input) -> Result<Vec<(u64, PathBuf)>, MeshError> {
    match input {
        Input::Cache(dir) => {
            let c = CacheDir::new(dir);
            Ok(c.frames()?
                .into_iter()
                .map(|f| (f, c.frame_path(f)))
                .collect())
        }
        Input::Pattern(p) => {
            let (dir, name) = pattern_parts(p);
            let name = name
                .map(|n| n.to_string_lossy().into_owned())
                .unwrap_or_default();
            let (prefix, suffix) = name.split_once("{}").ok_or_else(|| MeshError::Input {
                what: p.clone(),
                message: "the `{}` must be in the file name".into(),
                fix: "put the frame number placeholder in the file name, e.g. dir/fluid_{}.ply"
                    .into(),
            })?;
            let entries = std::fs::read_dir(dir).map_err(|e| MeshError::Input {
                what: dir.display().to_string(),
                message: format!("cannot list the folder ({e})"),
                fix: "check the pattern's folder".into(),
            })?;
            let mut out = Vec::new();
            for e in entries.flatten() {
                let n = e.file_name().to_string_lossy().into_owned();
                if let Some(mid) = n.strip_prefix(prefix).and_then(|r| r.strip_suffix(suffix)) {
                    if let Ok(f) = mid.parse::<u64>() {
                        out.push((f, e.path()));
                    }
                }
            }
            out.sort();
            Ok(out)
        }
    }
}

/// Positions must be finite and span fewer than 2^20 grid cubes per axis (the grid's key range).
/// Refuses a particle radius that disagrees with the data: the median distance from a sample
/// of particles to its nearest neighbour is compared with the spacing 2r the radius implies
/// (about 1 for a fluid at rest, 0.8-1.2 in splashes); outside [0.5, 2] the surface would be
/// empty or blobby, so the run stops with both numbers instead of writing it.
fn check_spacing(p: &[[f32; 3]], path: &Path, r: f64) -> Result<(), MeshError> {
    if p.len() < 8 {
        return Ok(());
    }
    let cell = 4.0 * r;
    let key = |x: &[f32; 3]| x.map(|c| (c as f64 / cell).floor() as i64);
    let mut grid: rustc_hash::FxHashMap<[i64; 3], Vec<u32>> = Default::default();
    for (i, x) in p.iter().enumerate() {
        grid.entry(key(x)).or_default().push(i as u32);
    }
    let step = (p.len() / 1000).max(1);
    let mut nearest: Vec<f64> = (0..p.len())
        .step_by(step)
        .map(|i| {
            let (x, c) = (p[i], key(&p[i]));
            let mut best = f64::INFINITY;
            for d in 0..27i64 {
                let o = [d % 3 - 1, d / 3 % 3 - 1, d / 9 - 1];
                let Some(list) = grid.get(&[c[0] + o[0], c[1] + o[1], c[2] + o[2]]) else {
                    continue;
                };
                for &j in list.iter().filter(|&&j| j as usize != i) {
                    let q = p[j as usize];
                    let d2: f64 = (0..3).map(|k| (x[k] as f64 - q[k] as f64).powi(2)).sum();
                    best = best.min(d2.sqrt());
                }
            }
            best
        })
        .collect();
    nearest.sort_by(f64::total_cmp);
    let median = nearest[nearest.len() / 2];
    let ratio = median / (2.0 * r);
    if (0.5..=2.0).contains(&ratio) {
        return Ok(());
    }
    let seen = if median.is_finite() {
        format!("{median:.3e} m")
    } else {
        format!("more than {:.3e} m", cell)
    };
    Err(MeshError::Input {
        what: path.display().to_string(),
        message: format!(
            "the particles lie {seen} apart (median nearest neighbour), but particle radius {r} m means a spacing of {:.3e} m",
            2.0 * r
        ),
        fix: if median == 0.0 {
            "most particles coincide with another; check the file".into()
        } else if median.is_finite() {
            format!("pass --particle-radius {:.3e} (half the spacing in the data)", median / 2.0)
        } else {
            "pass a larger --particle-radius: no sampled particle has a neighbour within 4 r".into()
        },
    })
}

fn check_positions(p: &[[f32; 3]], path: &Path, cube: f64) -> Result<(), MeshError> {
    let bad = |message: String, fix: &str| MeshError::Input {
        what: path.display().to_string(),
        message,
        fix: fix.into(),
    };
    if let Some(i) = p.iter().position(|x| x.iter().any(|c| !c.is_finite())) {
        return Err(bad(
            format!("particle {i} has a non-finite position"),
            "remove NaN/inf particles from the frame",
        ));
    }
    for k in 0..3 {
        let (lo, hi) = p
            .iter()
            .fold((f32::MAX, f32::MIN), |(a, b), x| (a.min(x[k]), b.max(x[k])));
        if !p.is_empty() && ((hi - lo) as f64 / cube) >= (1u64 << 20) as f64 - 64.0 {
            return Err(bad(
                format!(
                    "the particles span {:.1} m along axis {k}, more than 2^20 cubes of {cube} m",
                    hi - lo
                ),
                "drop stray particles far from the fluid, or raise --cube-size",
            ));
        }
    }
    Ok(())
}

/// Runs the job.
pub fn run(
    job: &MeshJob,
    stop: &StopToken,
    progress: &mut dyn FnMut(&MeshProgress),
) -> Result<MeshSummary, MeshError> {
    let start = Instant::now();
    let (params, fps) = resolve_params(job)?;
    let (frames, last_source) = select_frames(job)?;
    refuse_overwriting_inputs(job, &frames)?;
    let _lock = match job.frames {
        Some((a, b)) => OutputLock::frames(&job.output, a, b)?,
        None => OutputLock::exclusive(&job.output)?,
    };
    let settings = provenance::settings_fingerprint(job.format, &params);
    let input = input_record(job)?;
    refuse_other_inputs(job, &input)?;
    let plan = plan_frames(job, frames, &settings)?;
    let mut summary = MeshSummary {
        iso: params.iso.unwrap_or_default(),
        particle_radius: params.particle_radius,
        ..Default::default()
    };
    let total = plan.len();
    for (done, f) in plan.iter().enumerate() {
        let skipped = f.state == MeshState::Current && !job.force;
        let mut triangles = 0;
        if skipped {
            summary.skipped += 1;
        } else {
            if stop.requested() {
                return Err(MeshError::Stopped {
                    written: summary.written,
                    output: job.output.clone(),
                });
            }
            let record = provenance::record_comments(&f.source, &settings, &input);
            let out = job.mesh_path(f.frame);
            let stats = mesh_frame(job.format, &params, fps, f.frame, &f.path, &out, &record)?;
            triangles = stats.1;
            summary.add(&stats.0, triangles);
            summary.stale += usize::from(f.state == MeshState::Stale);
        }
        progress(&MeshProgress {
            frame: f.frame,
            done: done + 1,
            total,
            triangles,
            skipped,
        });
    }
    summary.deleted = delete_orphans(job, &plan, last_source)?;
    summary.solids = copy_solids(job)?;
    summary.wall = start.elapsed();
    Ok(summary)
}

/// A pattern's folder (`.` when it names none) and file name.
fn pattern_parts(pattern: &str) -> (&Path, Option<&std::ffi::OsStr>) {
    let path = Path::new(pattern);
    let dir = path
        .parent()
        .filter(|d| !d.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    (dir, path.file_name())
}

/// The input line of this job's meshes ([`provenance::input_record`]): the cache folder, or the
/// pattern's folder joined with its file name, relative to the output folder.
fn input_record(job: &MeshJob) -> Result<String, MeshError> {
    let (input, name) = match &job.input {
        Input::Cache(dir) => (dir.clone(), None),
        Input::Pattern(p) => {
            let (dir, name) = pattern_parts(p);
            (dir.to_path_buf(), name)
        }
    };
    let record = provenance::input_record(&job.output, &input).map_err(|source| MeshError::Io {
        path: input.clone(),
        source,
    })?;
    Ok(match name {
        Some(name) => format!("{record}/{}", name.to_string_lossy()),
        None => record,
    })
}

/// Refuses, before anything is written, to mesh into a folder that holds meshes rankine made
/// from another input (without `--force`): their frames would be replaced as stale and the rest
/// deleted as orphans, a mix of two simulations. Meshes that record no input (written before
/// meshes recorded it) count as this input's.
fn refuse_other_inputs(job: &MeshJob, input: &str) -> Result<(), MeshError> {
    if job.force {
        return Ok(());
    }
    let io = |path: &Path| {
        let path = path.to_path_buf();
        move |source| MeshError::Io { path, source }
    };
    let mut others = Vec::new();
    for e in std::fs::read_dir(&job.output).map_err(io(&job.output))? {
        let path = e.map_err(io(&job.output))?.path();
        let name = path.file_name().unwrap_or_default().to_string_lossy();
        if provenance::mesh_frame(&name).is_some() {
            if let Some(recorded) = provenance::recorded_input(&path) {
                if recorded != input {
                    others.push((path, recorded));
                }
            }
        }
    }
    others.sort();
    match others.first() {
        None => Ok(()),
        Some((path, recorded)) => Err(MeshError::Input {
            what: job.output.display().to_string(),
            message: format!(
                "holds {} meshes made from another input (e.g. {} from `{recorded}`, relative to this folder; this run's input is `{input}`); nothing was written",
                others.len(),
                path.file_name().unwrap_or_default().to_string_lossy()
            ),
            fix: "write to another folder with -o, or pass --force to replace and delete them".into(),
        }),
    }
}

/// One frame of a mesh job: its source, the source's fingerprint, and the state of its mesh.
struct FramePlan {
    frame: u64,
    path: PathBuf,
    source: String,
    state: MeshState,
}

/// Fingerprints every source frame and classifies its mesh, refusing before anything is
/// written when a mesh file rankine did not write would be replaced (without `--force`).
fn plan_frames(
    job: &MeshJob,
    frames: Vec<(u64, PathBuf)>,
    settings: &str,
) -> Result<Vec<FramePlan>, MeshError> {
    let mut plan = Vec::with_capacity(frames.len());
    for (frame, path) in frames {
        let source = provenance::source_fingerprint(&path).map_err(|source| MeshError::Io {
            path: path.clone(),
            source,
        })?;
        let out = job.mesh_path(frame);
        let state = provenance::mesh_state(&out, &source, Some(settings));
        if state == MeshState::Foreign && !job.force {
            return Err(MeshError::Input {
                what: out.display().to_string(),
                message: "exists but was not written by rankine (it has no rankine header); nothing was written".into(),
                fix: "move it away, write to another folder with -o, or pass --force to replace it".into(),
            });
        }
        plan.push(FramePlan {
            frame,
            path,
            source,
            state,
        });
    }
    Ok(plan)
}

/// Deletes the meshes rankine wrote in the job's folder (either format) whose frame has no
/// source frame any more (a shorter re-simulation), and returns how many.
/// Copies the cache's solid render meshes and `solids.csv` (as `poses.csv`) into
/// `OUT/solids/`, so that the mesh folder alone holds the whole shot for Blender; each file is
/// written atomically and only when its bytes change, so farm chunks may copy side by side.
/// Solid meshes of ours that the cache no longer has are deleted. Returns the number of solid
/// meshes; 0 for a PLY pattern (no cache).
fn copy_solids(job: &MeshJob) -> Result<usize, MeshError> {
    let Input::Cache(dir) = &job.input else {
        return Ok(0);
    };
    let cache = CacheDir::new(dir);
    let sources = cache.solid_meshes()?;
    let out = job.output.join("solids");
    if sources.is_empty() && !out.exists() {
        return Ok(0);
    }
    let io = |path: &Path| {
        let path = path.to_path_buf();
        move |source| MeshError::Io { path, source }
    };
    std::fs::create_dir_all(&out).map_err(io(&out))?;
    let ours = |p: &Path| cache::is_solid_mesh(p) || cache::is_solids_table(p);
    let mut copies: Vec<(PathBuf, PathBuf)> = sources
        .iter()
        .map(|s| (s.clone(), out.join(s.file_name().unwrap_or_default())))
        .collect();
    if cache.solids_path().exists() {
        copies.push((cache.solids_path(), out.join("poses.csv")));
    } else {
        let stale = out.join("poses.csv");
        if stale.exists() && ours(&stale) {
            std::fs::remove_file(&stale).map_err(io(&stale))?;
        }
    }
    for (from, to) in &copies {
        let bytes = std::fs::read(from).map_err(io(from))?;
        let done = cache::atomic::write_if_changed(to, &bytes, |p| job.force || ours(p));
        if done.map_err(io(to))? == cache::atomic::Replaced::Foreign {
            return Err(MeshError::Input {
                what: to.display().to_string(),
                message: "exists but was not written by rankine; the solids were not copied".into(),
                fix: "move it away, write to another folder with -o, or pass --force to replace it"
                    .into(),
            });
        }
    }
    for e in std::fs::read_dir(&out).map_err(io(&out))? {
        let p = e.map_err(io(&out))?.path();
        let kept = copies.iter().any(|(_, to)| *to == p);
        if !kept && p.extension().is_some_and(|x| x == "obj") && cache::is_solid_mesh(&p) {
            std::fs::remove_file(&p).map_err(io(&p))?;
        }
    }
    Ok(sources.len())
}

/// A ranged job (`--frames A..B`, a farm chunk) looks only at its own range, plus every frame
/// above it when B is at or past the last source frame (the chunk that ends the shot), so
/// that chunks writing one folder side by side never delete each other's meshes.
fn delete_orphans(job: &MeshJob, plan: &[FramePlan], last_source: u64) -> Result<usize, MeshError> {
    let sources: std::collections::HashSet<u64> = plan.iter().map(|f| f.frame).collect();
    let in_scope = |frame: u64| match job.frames {
        None => true,
        Some((a, b)) => (a..=b).contains(&frame) || (frame > b && b >= last_source),
    };
    let io = |path: &Path| {
        let path = path.to_path_buf();
        move |source| MeshError::Io { path, source }
    };
    // The input listed again: a simulation still running may have written frames since the job
    // began, and a chunk above this one may already have meshed them.
    let now: std::collections::HashSet<u64> = input_frames(&job.input)?
        .into_iter()
        .map(|(f, _)| f)
        .collect();
    let mut deleted = 0;
    for e in std::fs::read_dir(&job.output).map_err(io(&job.output))? {
        let path = e.map_err(io(&job.output))?.path();
        let name = path.file_name().unwrap_or_default().to_string_lossy();
        if let Some(frame) = provenance::mesh_frame(&name) {
            if in_scope(frame)
                && !sources.contains(&frame)
                && !now.contains(&frame)
                && provenance::is_rankine_mesh(&path)
            {
                std::fs::remove_file(&path).map_err(io(&path))?;
                deleted += 1;
            }
        }
    }
    Ok(deleted)
}

/// The settings fingerprint ([`provenance::settings_fingerprint`]) that `rankine mesh` records
/// when it meshes the cache at `cache` with `params` into `format`: what `farm status` compares
/// a shot's meshes against.
pub fn settings_for_cache(
    format: Format,
    params: &SurfaceParams,
    cache: &Path,
) -> Result<String, MeshError> {
    let job = MeshJob {
        input: Input::Cache(cache.to_path_buf()),
        output: cache.to_path_buf(),
        format,
        frames: None,
        params: params.clone(),
        force: false,
    };
    let (resolved, _) = resolve_params(&job)?;
    Ok(provenance::settings_fingerprint(format, &resolved))
}

/// The job's surface parameters completed from the cache's scene (particle radius) and
/// validated, with the calibrated iso value fixed; and the cache's frame rate (1/s) if known.
fn resolve_params(job: &MeshJob) -> Result<(SurfaceParams, Option<f64>), MeshError> {
    let mut params = job.params.clone();
    let mut fps = None;
    if let Input::Cache(dir) = &job.input {
        if let Some(scene) = CacheDir::new(dir).read_scene()? {
            if params.particle_radius <= 0.0 {
                params.particle_radius = scene.particle_radius;
            }
            fps = Some(scene.output.fps);
        }
    }
    if params.particle_radius <= 0.0 {
        return Err(MeshError::Input {
            what: "--particle-radius".into(),
            message: "is required for PLY sequences that are not a rankine cache".into(),
            fix: "pass --particle-radius R (metres)".into(),
        });
    }
    params
        .validate()
        .map_err(|(what, message)| MeshError::Input {
            what: format!("--{what}"),
            message,
            fix: "see `rankine mesh --help` for the ranges".into(),
        })?;
    params.iso = Some(params.iso_value());
    Ok((params, fps))
}

/// Refuses when a mesh this job writes is one of its input frames (the same file, also through
/// a symbolic link or `..`): `--force` must never replace particle clouds with meshes.
fn refuse_overwriting_inputs(job: &MeshJob, frames: &[(u64, PathBuf)]) -> Result<(), MeshError> {
    for (frame, input) in frames {
        let out = job.mesh_path(*frame);
        if let (Ok(a), Ok(b)) = (std::fs::canonicalize(&out), std::fs::canonicalize(input)) {
            if a == b {
                return Err(MeshError::Input {
                    what: out.display().to_string(),
                    message: format!(
                        "is the input particle frame {frame} of this command; writing the mesh there would destroy it (nothing was written)"
                    ),
                    fix: "write the meshes to another folder with -o".into(),
                });
            }
        }
    }
    Ok(())
}

/// The input's particle frames (number, path) within the job's frame range; at least one.
fn select_frames(job: &MeshJob) -> Result<(Vec<(u64, PathBuf)>, u64), MeshError> {
    let mut frames = input_frames(&job.input)?;
    let last_source = frames.iter().map(|(f, _)| *f).max().unwrap_or(0);
    if let Some((a, b)) = job.frames {
        frames.retain(|(f, _)| (a..=b).contains(f));
    }
    if frames.is_empty() {
        return Err(MeshError::Input {
            what: match &job.input {
                Input::Cache(d) => d.display().to_string(),
                Input::Pattern(p) => p.clone(),
            },
            message: "has no particle frames (in the requested range)".into(),
            fix: "check the path, the pattern or --frames".into(),
        });
    }
    Ok((frames, last_source))
}

/// The velocity and vorticity magnitude of the particles of `cloud`, for the mesh's vertex
/// attributes (PLY meshes only: OBJ has no per-vertex attributes); None when the frame has no
/// velocities (a point cloud from another tool). Without vorticity the magnitude is 0.
pub fn particle_fields(cloud: &ply::PointCloud) -> Option<ParticleFields> {
    if !cloud.has[3..6].iter().all(|&h| h) {
        return None;
    }
    let omega = cloud.has[8..11].iter().all(|&h| h);
    Some(ParticleFields {
        velocity: cloud
            .particles
            .iter()
            .map(|p| [p.0[3], p.0[4], p.0[5]])
            .collect(),
        vorticity: cloud
            .particles
            .iter()
            .map(|p| {
                if omega {
                    (p.0[8] * p.0[8] + p.0[9] * p.0[9] + p.0[10] * p.0[10]).sqrt()
                } else {
                    0.0
                }
            })
            .collect(),
    })
}

/// Meshes the particle frame `path` (number `frame`) into `out`, written atomically with the
/// frame's time, frame rate `fps` (1/s) and particle radius in its comments. Returns the
/// surface stage's statistics and the triangle count.
fn mesh_frame(
    format: Format,
    params: &SurfaceParams,
    fps: Option<f64>,
    frame: u64,
    path: &Path,
    out: &Path,
    record: &[String],
) -> Result<(SurfaceStats, usize), MeshError> {
    let cloud = cache::read_point_cloud(path)?;
    let positions = cloud.positions();
    check_positions(&positions, path, params.cube())?;
    check_spacing(&positions, path, params.particle_radius)?;
    let fields = (format == Format::Ply)
        .then(|| particle_fields(&cloud))
        .flatten();
    let limit = crate::memory::available();
    let (mesh, stats) = surface::reconstruct_within(&positions, fields.as_ref(), params, limit)
        .map_err(|e| MeshError::Input {
            what: path.display().to_string(),
            message: format!("{e}; nothing was written for this frame"),
            fix: format!(
                "use a coarser --cube-size (mesh.cube_size in a pipeline; now {} r; the grid's memory falls with the square of the cube size), or set RANKINE_MAX_MEMORY_MB=N if more memory is free",
                params.cube_size
            ),
        })?;
    // Unless tiny components were asked to be dropped, 8 or more particles always enclose some
    // volume at the calibrated iso value.
    if mesh.triangles.is_empty() && positions.len() >= 8 && params.min_component_triangles == 0 {
        return Err(MeshError::Input {
            what: path.display().to_string(),
            message: format!(
                "{} particles gave an empty mesh (iso {:.3}, particle radius {} m)",
                positions.len(),
                params.iso_value(),
                params.particle_radius
            ),
            fix: "check --particle-radius and --iso against the data".into(),
        });
    }
    let mut comments = vec![
        "rankine format 1".to_string(),
        format!("rankine frame {frame}"),
    ];
    if let Some(t) = cloud.meta("time") {
        comments.push(format!("rankine time {t}"));
    }
    if let Some(f) = fps
        .map(|f| f.to_string())
        .or_else(|| cloud.meta("fps").map(str::to_owned))
    {
        comments.push(format!("rankine fps {f}"));
    }
    comments.push(format!(
        "rankine particle_radius {}",
        params.particle_radius
    ));
    comments.extend_from_slice(record);
    let result = cache::atomic::write(out, |w| match format {
        Format::Ply => ply::write_mesh(w, &comments, &mesh),
        Format::Obj => obj::write_mesh(w, &comments, &mesh),
    });
    result.map_err(|source| MeshError::Io {
        path: out.to_path_buf(),
        source,
    })?;
    Ok((stats, mesh.triangles.len()))
}
