//! `rankine farm status OUT`: what a farm run (or any local run) has finished, read from the
//! output folder alone. Frames and meshes are written atomically, so a file on disk is a finished
//! one; no scheduler accounting is needed.

use super::plan::Kind;
use super::slurm::{self, Record};
use super::FarmError;
use crate::cache::CacheDir;
use crate::meshing::provenance::{self, MeshState};
use std::fmt;
use std::path::{Path, PathBuf};

/// Progress of one study variant.
#[derive(Clone, Debug, PartialEq)]
pub enum VariantState {
    /// No frame yet.
    NotStarted,
    /// Some frames; running, queued again, or stopped.
    InProgress,
    /// Every frame is on disk.
    Done,
    /// Went unstable; the message of its `UNSTABLE` file.
    Unstable(String),
}

/// One variant's row.
#[derive(Clone, Debug, PartialEq)]
pub struct Variant {
    /// Name.
    pub name: String,
    /// Frames on disk.
    pub frames: usize,
    /// Last frame of the variant, when known.
    pub last_frame: Option<u64>,
    /// State.
    pub state: VariantState,
}

/// What an output folder holds.
#[derive(Clone, Debug)]
pub enum Report {
    /// A shot.
    Pipeline {
        /// Output folder.
        output: PathBuf,
        /// Last frame, when known (from the farm record or the cache's scene).
        last_frame: Option<u64>,
        /// Frames in `OUT/cache/frames`.
        simulated: Vec<u64>,
        /// Frames whose mesh in `OUT/meshes` is current (made from the cached frame now on disk).
        meshed: Vec<u64>,
        /// Frames whose whitewater in `OUT/whitewater` is current, when the shot has a
        /// whitewater job (or, without a farm record, a whitewater folder).
        whitewater: Option<Vec<u64>>,
        /// Assembled Blender files in `OUT`.
        blends: Vec<PathBuf>,
        /// The farm record, when the run was submitted by `rankine farm`.
        record: Option<Record>,
    },
    /// A study.
    Study {
        /// Output folder.
        output: PathBuf,
        /// Variants in study order (or folder order without a record).
        variants: Vec<Variant>,
        /// `OUT/study.csv` exists.
        table: bool,
        /// Charts in `OUT/charts`.
        charts: Vec<PathBuf>,
        /// The farm record.
        record: Option<Record>,
    },
}

impl Report {
    /// True when everything the run is meant to produce is on disk.
    pub fn is_complete(&self) -> bool {
        match self {
            Report::Pipeline {
                last_frame,
                simulated,
                meshed,
                whitewater,
                blends,
                record,
                ..
            } => {
                let Some(last) = last_frame else {
                    return false;
                };
                let all = |v: &[u64]| missing(v, *last).is_empty();
                // The assembly job's label is the .blend it writes.
                let blend_done = match record
                    .as_ref()
                    .and_then(|r| r.jobs.iter().find(|j| j.name == "assemble"))
                {
                    Some(job) => job
                        .labels
                        .first()
                        .is_some_and(|b| blends.iter().any(|p| p == Path::new(b))),
                    None => true,
                };
                all(simulated) && all(meshed) && whitewater.as_deref().is_none_or(all) && blend_done
            }
            Report::Study {
                variants,
                table,
                charts,
                ..
            } => {
                *table
                    && !charts.is_empty()
                    && variants
                        .iter()
                        .all(|v| matches!(v.state, VariantState::Done | VariantState::Unstable(_)))
            }
        }
    }
}

/// Frames of `0..=last` that `have` lacks, as inclusive ranges.
pub fn missing(have: &[u64], last: u64) -> Vec<(u64, u64)> {
    let set: std::collections::BTreeSet<u64> = have.iter().copied().collect();
    let mut out: Vec<(u64, u64)> = Vec::new();
    for f in 0..=last {
        if set.contains(&f) {
            continue;
        }
        match out.last_mut() {
            Some((_, b)) if *b + 1 == f => *b = f,
            _ => out.push((f, f)),
        }
    }
    out
}

fn ranges(r: &[(u64, u64)]) -> String {
    r.iter()
        .map(|&(a, b)| {
            if a == b {
                a.to_string()
            } else {
                format!("{a}..{b}")
            }
        })
        .collect::<Vec<_>>()
        .join(", ")
}

fn io(path: &Path) -> impl FnOnce(std::io::Error) -> FarmError + '_ {
    move |source| FarmError::Io {
        path: path.to_path_buf(),
        source,
    }
}

fn cache_err(e: crate::cache::CacheError, path: &Path) -> FarmError {
    FarmError::Invalid {
        path: path.to_path_buf(),
        message: e.to_string(),
        fix: "check the cache folder".into(),
    }
}

/// Frames whose mesh in `dir` is current: made by rankine from the frame now in `cache` (a mesh
/// of a re-simulated frame is stale and counts as missing) and, when `settings` (a settings
/// fingerprint) is given, with those settings. Without a farm record the status knows only the
/// output folder, not the settings; `rankine mesh` checks them when it runs.
fn current_meshes(
    cache: &CacheDir,
    dir: &Path,
    settings: Option<&str>,
) -> Result<Vec<u64>, FarmError> {
    let mut out = Vec::new();
    for frame in mesh_frames(dir)? {
        let source = cache.frame_path(frame);
        let Ok(fingerprint) = provenance::source_fingerprint(&source) else {
            continue; // no source frame: not a mesh of this shot
        };
        let current = ["ply", "obj"].iter().any(|ext| {
            let mesh = dir.join(format!("fluid_{frame:04}.{ext}"));
            provenance::mesh_state(&mesh, &fingerprint, settings) == MeshState::Current
        });
        if current {
            out.push(frame);
        }
    }
    Ok(out)
}

/// Mesh frames (`fluid_NNNN.ply|obj`) in `dir`.
fn mesh_frames(dir: &Path) -> Result<Vec<u64>, FarmError> {
    if !dir.exists() {
        return Ok(Vec::new());
    }
    let mut out = Vec::new();
    for e in std::fs::read_dir(dir).map_err(io(dir))? {
        let name = e
            .map_err(io(dir))?
            .file_name()
            .to_string_lossy()
            .into_owned();
        if let Some(n) = provenance::mesh_frame(&name) {
            out.push(n);
        }
    }
    out.sort_unstable();
    out.dedup();
    Ok(out)
}

fn files_with(dir: &Path, exts: &[&str]) -> Result<Vec<PathBuf>, FarmError> {
    if !dir.exists() {
        return Ok(Vec::new());
    }
    let mut out = Vec::new();
    for e in std::fs::read_dir(dir).map_err(io(dir))? {
        let p = e.map_err(io(dir))?.path();
        if p.extension().is_some_and(|x| exts.iter().any(|e| x == *e)) {
            out.push(p);
        }
    }
    out.sort();
    Ok(out)
}

/// The settings fingerprint the shot's mesh jobs record, from the `[mesh]` settings in the farm
/// record; None without a record, or before the simulation has written the cache's scene.
fn recorded_mesh_settings(
    record: &Option<Record>,
    cache: &CacheDir,
) -> Result<Option<String>, FarmError> {
    let Some(mesh) = record.as_ref().and_then(|r| r.mesh.as_ref()) else {
        return Ok(None);
    };
    if cache.read_scene().ok().flatten().is_none() {
        return Ok(None);
    }
    crate::meshing::settings_for_cache(mesh.format, &mesh.params(0.0), cache.root())
        .map(Some)
        .map_err(|e| FarmError::Invalid {
            path: cache.root().to_path_buf(),
            message: e.to_string(),
            fix: "check the cache and the pipeline's [mesh] settings".into(),
        })
}

fn recorded_last_frame(cache: &CacheDir) -> Result<Option<u64>, FarmError> {
    cache
        .read_scene()
        .map(|s| s.map(|s| s.last_frame()))
        .map_err(|e| cache_err(e, cache.root()))
}

/// Reads the output folder `out` of a pipeline or study.
pub fn read(out: &Path) -> Result<Report, FarmError> {
    let record = slurm::read_record(out)?;
    let kind = match &record {
        Some(r) => r.kind,
        None if out.join("variants").is_dir() => Kind::Study,
        None if out.join("cache").is_dir() => Kind::Pipeline,
        None => {
            return Err(FarmError::Invalid {
                path: out.to_path_buf(),
                message: "neither a shot's output (cache/, meshes/) nor a study's (variants/)"
                    .into(),
                fix: "pass the `output` folder of the pipeline or study".into(),
            })
        }
    };
    match kind {
        Kind::Pipeline => {
            let cache = CacheDir::new(out.join("cache"));
            let simulated = cache.frames().map_err(|e| cache_err(e, cache.root()))?;
            let settings = recorded_mesh_settings(&record, &cache)?;
            let last_frame = match &record {
                Some(r) => r.last_frames.first().map(|(_, l)| *l),
                None => recorded_last_frame(&cache)?,
            };
            let ww_dir = out.join("whitewater");
            let wants_whitewater = match &record {
                Some(r) => r.jobs.iter().any(|j| j.name == "whitewater"),
                None => ww_dir.is_dir(),
            };
            let whitewater = if wants_whitewater {
                let params = record.as_ref().and_then(|r| r.whitewater.as_ref());
                Some(
                    crate::whitewater::current_frames(cache.root(), &ww_dir, params).map_err(
                        |e| FarmError::Invalid {
                            path: ww_dir.clone(),
                            message: e.to_string(),
                            fix: "check the cache and the whitewater folder".into(),
                        },
                    )?,
                )
            } else {
                None
            };
            Ok(Report::Pipeline {
                output: out.to_path_buf(),
                last_frame,
                simulated,
                meshed: current_meshes(&cache, &out.join("meshes"), settings.as_deref())?,
                whitewater,
                blends: files_with(out, &["blend"])?,
                record,
            })
        }
        Kind::Study => {
            let names: Vec<(String, Option<u64>)> = match &record {
                Some(r) => r
                    .last_frames
                    .iter()
                    .map(|(n, l)| (n.clone(), Some(*l)))
                    .collect(),
                None => {
                    let dir = out.join("variants");
                    let mut v = Vec::new();
                    for e in std::fs::read_dir(&dir).map_err(io(&dir))? {
                        let e = e.map_err(io(&dir))?;
                        if e.path().is_dir() {
                            v.push((e.file_name().to_string_lossy().into_owned(), None));
                        }
                    }
                    v.sort();
                    v
                }
            };
            let mut variants = Vec::new();
            for (name, last) in names {
                let dir = crate::study::variant_dir(out, &name);
                let cache = CacheDir::new(&dir);
                let frames = cache.frames().map_err(|e| cache_err(e, &dir))?;
                let last_frame = match last {
                    Some(l) => Some(l),
                    None => recorded_last_frame(&cache)?,
                };
                let unstable = std::fs::read_to_string(dir.join("UNSTABLE")).ok();
                let state = match (unstable, last_frame) {
                    (Some(m), _) => VariantState::Unstable(m.trim().to_string()),
                    _ if frames.is_empty() => VariantState::NotStarted,
                    (None, Some(l)) if missing(&frames, l).is_empty() => VariantState::Done,
                    _ => VariantState::InProgress,
                };
                variants.push(Variant {
                    name,
                    frames: frames.len(),
                    last_frame,
                    state,
                });
            }
            Ok(Report::Study {
                output: out.to_path_buf(),
                variants,
                table: out.join("study.csv").exists(),
                charts: files_with(&out.join("charts"), &["png", "svg"])?,
                record,
            })
        }
    }
}

fn write_record(f: &mut fmt::Formatter<'_>, record: &Option<Record>) -> fmt::Result {
    let Some(r) = record else {
        return writeln!(f, "jobs: none recorded (not submitted with rankine farm)");
    };
    let jobs: Vec<String> = r
        .jobs
        .iter()
        .map(|j| {
            if j.tasks > 1 {
                format!("{} {} ({} tasks)", j.name, j.id, j.tasks)
            } else {
                format!("{} {}", j.name, j.id)
            }
        })
        .collect();
    writeln!(
        f,
        "jobs (submitted at unix time {}): {}",
        r.submitted_unix,
        jobs.join(", ")
    )?;
    let ids: Vec<&str> = r.jobs.iter().map(|j| j.id.as_str()).collect();
    writeln!(f, "watch: squeue -j {}", ids.join(","))
}

impl fmt::Display for Report {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Report::Pipeline {
                output,
                last_frame,
                simulated,
                meshed,
                whitewater,
                blends,
                record,
            } => {
                writeln!(f, "shot output {}", output.display())?;
                let line = |have: &[u64]| match last_frame {
                    Some(l) => {
                        let m = missing(have, *l);
                        if m.is_empty() {
                            format!("{}/{} frames, complete", have.len(), l + 1)
                        } else {
                            format!("{}/{} frames, missing {}", have.len(), l + 1, ranges(&m))
                        }
                    }
                    None => format!("{} frames (end unknown)", have.len()),
                };
                writeln!(f, "simulation: {}", line(simulated))?;
                writeln!(f, "meshes:     {}", line(meshed))?;
                if let Some(ww) = whitewater {
                    writeln!(f, "whitewater: {}", line(ww))?;
                }
                for b in blends {
                    writeln!(f, "blender:    {}", b.display())?;
                }
                write_record(f, record)?;
            }
            Report::Study {
                output,
                variants,
                table,
                charts,
                record,
            } => {
                writeln!(f, "study output {}", output.display())?;
                let width = variants
                    .iter()
                    .map(|v| v.name.len())
                    .max()
                    .unwrap_or(7)
                    .max(7);
                writeln!(f, "{:width$}  {:>9}  state", "variant", "frames")?;
                for v in variants {
                    let frames = match v.last_frame {
                        Some(l) => format!("{}/{}", v.frames, l + 1),
                        None => v.frames.to_string(),
                    };
                    let state = match &v.state {
                        VariantState::NotStarted => "not started".to_string(),
                        VariantState::InProgress => {
                            "in progress (running, queued or stopped)".into()
                        }
                        VariantState::Done => "done".into(),
                        VariantState::Unstable(m) => format!("unstable: {m}"),
                    };
                    writeln!(f, "{:width$}  {frames:>9}  {state}", v.name)?;
                }
                writeln!(
                    f,
                    "study.csv: {}; charts: {}",
                    if *table { "written" } else { "not yet" },
                    charts.len()
                )?;
                write_record(f, record)?;
            }
        }
        writeln!(
            f,
            "{}",
            if self.is_complete() {
                "complete"
            } else {
                "incomplete"
            }
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn missing_ranges() {
        assert_eq!(missing(&[0, 1, 2], 2), vec![]);
        assert_eq!(missing(&[0, 2, 5], 6), vec![(1, 1), (3, 4), (6, 6)]);
        assert_eq!(missing(&[], 3), vec![(0, 3)]);
        assert_eq!(ranges(&missing(&[1], 4)), "0, 2..4");
    }
}
