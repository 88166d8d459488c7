//! The whitewater stage: spray, foam and bubbles from cached frames (Ihmsen, Akinci, Akinci,
//! Teschner, "Unified spray, foam and bubbles for particle-based fluids", The Visual Computer
//! 2012), as a post-process with its own output folder. It reads the frame cache and writes
//! `OUT/whitewater/ww_NNNN.ply` (x y z, vx vy vz, type, lifetime) and `stats.csv`; it costs
//! nothing unless a shot asks for it, and can be re-run with other settings without simulating
//! again.
//!
//! Per frame n: the particles alive at frame n-1 are advanced to frame n in the fluid velocity
//! field of frames n-1 and n ([`advect`]); then every fluid particle of frame n spawns new ones
//! by its potentials ([`potentials`], [`diffuse::births`]), and the frame is written.
//!
//! **Resume.** The state of the stage after frame n is exactly what `ww_n.ply` holds (it is
//! rounded to the file's single precision after every frame), so a killed run continues from the
//! last written frame and gives the same bytes as an uninterrupted one, and `--frames A..B`
//! starts from `ww_{A-1}.ply`. Each file records the settings' fingerprint, the fingerprint of
//! its fluid frame and that of the previous whitewater frame; a rerun recomputes from the first
//! frame whose record does not match, and skips the rest.

pub mod advect;
pub mod colliders;
pub mod diffuse;
pub mod fluid;
pub mod params;
pub mod potentials;

pub use params::WhitewaterParams;

use crate::cache::{atomic, CacheDir, CacheError};
use crate::io::ply::{self, DiffuseVertex};
use crate::lock::{LockError, OutputLock};
use crate::meshing::provenance::source_fingerprint;
use crate::scene::{Assets, Scene};
use crate::sim::solids::bodies::Bodies;
use crate::stop::StopToken;
use crate::{Real, Vec3};
use diffuse::{Diffuse, Kind};
use fluid::FluidFrame;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// Header of `OUT/whitewater/stats.csv`: per frame the counts of each type, the births of the
/// frame, the foam whose lifetime ended and the particles that left the domain over the
/// interval before it, the leak-test corrections, the most substeps any particle took and the
/// substeps of all particles together (the stage's work).
pub const STATS_HEADER: &str =
    "frame,time,spray,foam,bubbles,born,expired,escaped,pushed_out,substeps,particle_substeps";

/// First header comment of a whitewater frame.
const MAGIC: &str = "rankine whitewater 1";

/// Why the stage failed. Nothing already written is deleted.
#[derive(Debug, thiserror::Error)]
pub enum WhitewaterError {
    /// The cache cannot serve.
    #[error("{path}: {message}. Fix: {fix}")]
    Input {
        /// The file or folder.
        path: PathBuf,
        /// What is wrong.
        message: String,
        /// What to do.
        fix: String,
    },
    /// The settings are invalid.
    #[error("{0}")]
    Settings(String),
    /// Reading the cache failed.
    #[error(transparent)]
    Cache(#[from] CacheError),
    /// The output folder is locked by another writer.
    #[error(transparent)]
    Lock(#[from] LockError),
    /// Writing failed.
    #[error("cannot write {path}: {source}")]
    Write {
        /// The file.
        path: PathBuf,
        /// Underlying error.
        source: std::io::Error,
    },
    /// A stop was requested; frames up to `last` are on disk.
    #[error("stopped on request; whitewater frames up to {last:?} are written to {output}")]
    Stopped {
        /// Last written frame.
        last: Option<u64>,
        /// The whitewater folder.
        output: PathBuf,
    },
}

/// One run of the stage.
#[derive(Clone, Debug)]
pub struct WhitewaterJob {
    /// The frame cache (a `rankine simulate` output folder).
    pub cache: PathBuf,
    /// Output folder; the stage writes `OUTPUT/whitewater/`.
    pub output: PathBuf,
    /// Inclusive frame range (default: every cached frame).
    pub frames: Option<(u64, u64)>,
    /// Recompute the frames of the range even when they are current.
    pub force: bool,
    /// Model settings.
    pub params: WhitewaterParams,
}

impl WhitewaterJob {
    /// `OUTPUT/whitewater`.
    pub fn dir(&self) -> PathBuf {
        self.output.join("whitewater")
    }

    /// `OUTPUT/whitewater/ww_NNNN.ply`.
    pub fn frame_path(&self, frame: u64) -> PathBuf {
        frame_path(&self.dir(), frame)
    }
}

/// `DIR/ww_NNNN.ply`.
pub fn frame_path(dir: &Path, frame: u64) -> PathBuf {
    dir.join(format!("ww_{frame:04}.ply"))
}

/// Progress after each frame.
#[derive(Clone, Copy, Debug)]
pub struct WhitewaterProgress {
    /// The frame just finished.
    pub frame: u64,
    /// Frames done of the range.
    pub done: usize,
    /// Frames in the range.
    pub total: usize,
    /// Diffuse particles alive.
    pub particles: usize,
}

/// What a run did.
#[derive(Clone, Debug, Default)]
pub struct WhitewaterSummary {
    /// Frames computed and written.
    pub written: usize,
    /// Frames that were current and skipped.
    pub skipped: usize,
    /// Diffuse particles at the last frame of the range, by type (spray, foam, bubbles).
    pub last_counts: [usize; 3],
    /// Largest number of diffuse particles at any computed frame.
    pub peak: usize,
    /// Wall time (s).
    pub wall: f64,
}

/// The parts of a cached fluid frame the stage needs.
struct Source {
    fluid: FluidFrame,
    time: f64,
    domain: (Vec3, Vec3),
}

fn input_err(path: &Path, message: impl Into<String>, fix: impl Into<String>) -> WhitewaterError {
    WhitewaterError::Input {
        path: path.to_path_buf(),
        message: message.into(),
        fix: fix.into(),
    }
}

fn read_source(cache: &CacheDir, frame: u64, h: Real) -> Result<Source, WhitewaterError> {
    let path = cache.frame_path(frame);
    let cloud = cache.read_frame(frame)?;
    let fluid = FluidFrame::new(&cloud, h).map_err(|why| {
        input_err(
            &path,
            why,
            "the frame was written by a rankine older than the whitewater stage; simulate again with `rankine simulate SCENE -o CACHE --force`",
        )
    })?;
    let time = cloud
        .meta("time")
        .and_then(|t| t.parse().ok())
        .ok_or_else(|| {
            input_err(
                &path,
                "it has no `rankine time` comment",
                "use a rankine cache",
            )
        })?;
    let domain = cloud
        .comments
        .iter()
        .find_map(|c| c.strip_prefix("rankine domain "))
        .and_then(|d| {
            let v: Vec<Real> = d
                .split_whitespace()
                .filter_map(|s| s.parse().ok())
                .collect();
            (v.len() == 6).then(|| (Vec3::new(v[0], v[1], v[2]), Vec3::new(v[3], v[4], v[5])))
        })
        .ok_or_else(|| {
            input_err(
                &path,
                "it has no `rankine domain` comment",
                "simulate again with `rankine simulate SCENE -o CACHE --force`",
            )
        })?;
    Ok(Source {
        fluid,
        time,
        domain,
    })
}

/// The record a whitewater frame carries: settings, its fluid frame, the previous whitewater
/// frame.
fn record(settings: &str, source: &str, previous: &str) -> [String; 3] {
    [
        format!("rankine settings {settings}"),
        format!("rankine source {source}"),
        format!("rankine previous {previous}"),
    ]
}

/// Reads a whitewater frame back as the stage's state, with its header comments.
pub fn read_frame(path: &Path) -> Result<(Diffuse, Vec<String>), WhitewaterError> {
    let file = std::fs::File::open(path)
        .map_err(|e| input_err(path, e.to_string(), "run the frames before it first"))?;
    let (verts, comments) = ply::read_diffuse(std::io::BufReader::new(file)).map_err(|e| {
        input_err(
            path,
            format!("not a readable whitewater frame ({e})"),
            "rerun the stage with --force over its range",
        )
    })?;
    let mut d = Diffuse::default();
    for v in verts {
        let a = v.0;
        let kind = Kind::from_code(a[6]).ok_or_else(|| {
            input_err(
                path,
                format!("a particle has type {}", a[6]),
                "rerun with --force",
            )
        })?;
        d.x.push(Vec3::new(a[0] as Real, a[1] as Real, a[2] as Real));
        d.v.push(Vec3::new(a[3] as Real, a[4] as Real, a[5] as Real));
        d.kind.push(kind);
        d.life.push(a[7] as Real);
    }
    Ok((d, comments))
}

fn write_frame(
    path: &Path,
    frame: u64,
    time: f64,
    fps: f64,
    r: f64,
    rec: &[String; 3],
    d: &Diffuse,
) -> Result<(), WhitewaterError> {
    let mut comments = vec![
        MAGIC.to_string(),
        format!("rankine frame {frame}"),
        format!("rankine time {time:.9}"),
        format!("rankine fps {fps}"),
        format!("rankine particle_radius {r}"),
    ];
    comments.extend(rec.iter().cloned());
    let verts: Vec<DiffuseVertex> = (0..d.len())
        .map(|i| {
            let (x, v) = (d.x[i], d.v[i]);
            DiffuseVertex([
                x.x as f32,
                x.y as f32,
                x.z as f32,
                v.x as f32,
                v.y as f32,
                v.z as f32,
                d.kind[i] as u8 as f32,
                d.life[i] as f32,
            ])
        })
        .collect();
    atomic::write(path, |w| ply::write_diffuse(w, &comments, &verts)).map_err(|source| {
        WhitewaterError::Write {
            path: path.to_path_buf(),
            source,
        }
    })
}

/// Whether `path` is a whitewater frame this stage wrote (by its first header comment).
pub fn is_ours(path: &Path) -> bool {
    let mut head = [0u8; 128];
    let n = std::fs::File::open(path)
        .and_then(|mut f| std::io::Read::read(&mut f, &mut head))
        .unwrap_or(0);
    String::from_utf8_lossy(&head[..n]).contains(MAGIC)
}

/// The recorded header comments of an existing whitewater frame, if it is readable.
fn recorded(path: &Path) -> Option<Vec<String>> {
    let file = std::fs::File::open(path).ok()?;
    let mut reader = ply_rs_bw::parser::Reader::new(std::io::BufReader::new(file));
    let header = ply_rs_bw::parser::Parser::<DiffuseVertex>::new()
        .read_header(&mut reader)
        .ok()?;
    Some(header.comments.clone())
}

/// The frames of the whitewater folder `dir` that are current for the frame cache `cache`: each
/// written by this stage from the fluid frame now in the cache, continuing the whitewater file
/// before it, and with `params` when given (what `rankine farm status` reports). The chain
/// stops at the first frame that is missing or stale, since every later one was advected from
/// it.
pub fn current_frames(
    cache: &Path,
    dir: &Path,
    params: Option<&WhitewaterParams>,
) -> Result<Vec<u64>, WhitewaterError> {
    let cache = CacheDir::new(cache);
    let settings = params.map(|p| format!("rankine settings {}", p.fingerprint()));
    let mut previous = "none".to_string();
    let mut out = Vec::new();
    for frame in cache.frames()? {
        let path = frame_path(dir, frame);
        let Some(comments) = recorded(&path).filter(|_| is_ours(&path)) else {
            break;
        };
        let Ok(source) = source_fingerprint(&cache.frame_path(frame)) else {
            break;
        };
        let has = |line: &str| comments.iter().any(|c| c == line);
        let current = has(&format!("rankine source {source}"))
            && has(&format!("rankine previous {previous}"))
            && settings.as_deref().is_none_or(has);
        if !current {
            break;
        }
        previous = match source_fingerprint(&path) {
            Ok(fp) => fp,
            Err(_) => break,
        };
        out.push(frame);
    }
    Ok(out)
}

/// Builds the solids of the cached scene for the leak test.
fn colliders(
    cache: &CacheDir,
    scene: &Scene,
    last: u64,
) -> Result<colliders::Colliders, WhitewaterError> {
    let assets = Assets::load(scene).map_err(|e| {
        input_err(
            &cache.scene_path(),
            format!("cannot load the scene's solids: {e}"),
            "keep the scene's mesh and VDB files where the scene names them",
        )
    })?;
    let bodies = Bodies::new(scene, &assets).map_err(|e| {
        input_err(
            &cache.scene_path(),
            format!("cannot build the scene's solids: {e}"),
            "check the cached scene",
        )
    })?;
    let rows = cache.read_solids(last)?;
    colliders::Colliders::new(bodies, &rows, scene.support_radius())
        .map_err(|m| input_err(&cache.solids_path(), m, "simulate again with --force"))
}

/// Runs the stage: see the module documentation. Frames before the range must have been
/// computed (the range then starts from `ww_{A-1}.ply`).
pub fn run(
    job: &WhitewaterJob,
    stop: &StopToken,
    progress: &mut dyn FnMut(&WhitewaterProgress),
) -> Result<WhitewaterSummary, WhitewaterError> {
    let start = Instant::now();
    job.params.validate().map_err(WhitewaterError::Settings)?;
    let cache = CacheDir::new(&job.cache);
    let scene = cache.read_scene()?.ok_or_else(|| {
        input_err(
            &job.cache,
            "is not a rankine frame cache (no scene.toml)",
            "give the folder `rankine simulate -o` wrote",
        )
    })?;
    let frames = cache.frames()?;
    let (Some(&first), Some(&last)) = (frames.first(), frames.last()) else {
        return Err(input_err(
            &cache.frames_dir(),
            "holds no frames",
            "simulate first",
        ));
    };
    let (a, b) = job.frames.unwrap_or((first, last));
    if a > b || a < first || b > last {
        return Err(input_err(
            &cache.frames_dir(),
            format!("the range {a}..{b} is outside the cached frames {first}..{last}"),
            format!("use --frames within {first}..{last}"),
        ));
    }
    if let Some(gap) = (a..=b).find(|f| frames.binary_search(f).is_err()) {
        return Err(input_err(
            &cache.frame_path(gap),
            "is missing",
            "resume the simulation first",
        ));
    }
    let dir = job.dir();
    std::fs::create_dir_all(&dir).map_err(|source| WhitewaterError::Write {
        path: dir.clone(),
        source,
    })?;
    let _lock = OutputLock::exclusive(&dir)?;
    for f in a..=b {
        let p = frame_path(&dir, f);
        if p.exists() && !is_ours(&p) {
            return Err(input_err(
                &p,
                "exists and was not written by rankine's whitewater stage; nothing was changed",
                "move it away or choose another output folder",
            ));
        }
    }
    let p = &job.params;
    let settings = p.fingerprint();
    let (r, h) = (scene.particle_radius, scene.support_radius() as Real);
    let fps = scene.output.fps;
    let g = Vec3::new(
        scene.gravity[0] as Real,
        scene.gravity[1] as Real,
        scene.gravity[2] as Real,
    );
    let solids = colliders(&cache, &scene, last)?;
    let stats_path = dir.join("stats.csv");
    let mut stats = read_stats(&stats_path, a)?;
    let mut summary = WhitewaterSummary::default();
    // The state before frame a, and the fingerprint of the file it came from.
    let (mut state, mut previous, mut prev_source) = if a == first {
        (Diffuse::default(), "none".to_string(), None)
    } else {
        let pf = frame_path(&dir, a - 1);
        let (d, _) = read_frame(&pf)?;
        let fp = source_fingerprint(&pf)
            .map_err(|e| input_err(&pf, e.to_string(), "check the folder"))?;
        (d, fp, Some(read_source(&cache, a - 1, h)?))
    };
    let mut computing = job.force;
    for (done, frame) in (a..=b).enumerate() {
        let out = frame_path(&dir, frame);
        let src_fp = source_fingerprint(&cache.frame_path(frame))
            .map_err(|e| input_err(&cache.frame_path(frame), e.to_string(), "check the cache"))?;
        let rec = record(&settings, &src_fp, &previous);
        if !computing && recorded(&out).is_some_and(|c| rec.iter().all(|l| c.contains(l))) {
            // Current: its state becomes the next frame's input only if a later one is stale.
            summary.skipped += 1;
            previous = source_fingerprint(&out)
                .map_err(|e| input_err(&out, e.to_string(), "check the folder"))?;
            prev_source = None;
            progress(&WhitewaterProgress {
                frame,
                done: done + 1,
                total: (b - a + 1) as usize,
                particles: 0,
            });
            continue;
        }
        if !computing && frame > a && prev_source.is_none() {
            // The first stale frame after current ones: continue from the last current file.
            let pf = frame_path(&dir, frame - 1);
            state = read_frame(&pf)?.0;
            prev_source = Some(read_source(&cache, frame - 1, h)?);
        }
        computing = true;
        if stop.requested() {
            return Err(WhitewaterError::Stopped {
                last: frame.checked_sub(1),
                output: dir,
            });
        }
        let src = read_source(&cache, frame, h)?;
        let mut report = advect::AdvectReport::default();
        if let Some(prev) = &prev_source {
            let interval = advect::Interval {
                a: &prev.fluid,
                b: &src.fluid,
                t0: prev.time,
                dt: src.time - prev.time,
                gravity: g,
                r: r as Real,
                domain: src.domain,
                colliders: &solids,
            };
            report = advect::advance(&mut state, &interval, p);
        }
        let pot = potentials::potentials(&src.fluid, p, r as Real);
        let (lo, hi) = src.domain;
        let free = |x: Vec3| x.cmpge(lo).all() && x.cmple(hi).all() && solids.is_free(x, src.time);
        let mut born = diffuse::births(&src.fluid, &pot, p, frame, 1.0 / fps, r as Real, &free);
        // A fluid particle may itself sit within the simulation's leak skin of a wall.
        for (x, v) in born.x.iter_mut().zip(born.v.iter_mut()) {
            solids.push_out(x, v, src.time, r);
        }
        advect::classify(&mut born, &src.fluid, p);
        let n_born = born.len();
        state.extend(born);
        state.quantize();
        write_frame(&out, frame, src.time, fps, r, &rec, &state)?;
        let c = state.counts();
        stats.push(format!(
            "{frame},{:.9},{},{},{},{n_born},{},{},{},{},{}",
            src.time,
            c[0],
            c[1],
            c[2],
            report.expired,
            report.escaped,
            report.pushed_out,
            report.substeps,
            report.particle_substeps
        ));
        write_stats(&stats_path, &stats)?;
        summary.written += 1;
        summary.peak = summary.peak.max(state.len());
        summary.last_counts = c;
        previous = source_fingerprint(&out)
            .map_err(|e| input_err(&out, e.to_string(), "check the folder"))?;
        let particles = state.len();
        prev_source = Some(src);
        progress(&WhitewaterProgress {
            frame,
            done: done + 1,
            total: (b - a + 1) as usize,
            particles,
        });
    }
    summary.wall = start.elapsed().as_secs_f64();
    Ok(summary)
}

/// Data lines of `stats.csv` for frames before `before`.
fn read_stats(path: &Path, before: u64) -> Result<Vec<String>, WhitewaterError> {
    let Ok(text) = std::fs::read_to_string(path) else {
        return Ok(Vec::new());
    };
    Ok(text
        .lines()
        .skip(1)
        .filter(|l| {
            l.split(',')
                .next()
                .and_then(|f| f.parse::<u64>().ok())
                .is_some_and(|f| f < before)
        })
        .map(str::to_string)
        .collect())
}

fn write_stats(path: &Path, lines: &[String]) -> Result<(), WhitewaterError> {
    let mut text = format!("{STATS_HEADER}\n");
    for l in lines {
        text.push_str(l);
        text.push('\n');
    }
    atomic::write_bytes(path, text.as_bytes()).map_err(|source| WhitewaterError::Write {
        path: path.to_path_buf(),
        source,
    })
}
