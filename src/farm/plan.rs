//! What a farm runs, independent of the scheduler: jobs, arrays of tasks, dependencies and
//! resources, each task an exact `rankine` command line with absolute paths.
//!
//! A shot (pipeline file) becomes
//! 1. `simulate`: `rankine simulate SCENE -o OUT/cache --resume`, one task;
//! 2. `mesh`: an array, one task per frame chunk, `rankine mesh OUT/cache -o OUT/meshes
//!    --frames A..B` with the pipeline's mesh settings, after `simulate` succeeded;
//! 3. `whitewater` (when the pipeline has a `[whitewater]` table): `rankine whitewater
//!    OUT/cache -o OUT --config OUT/farm/whitewater.toml`, one task after `simulate`, beside the
//!    meshing. One task, not chunks: each whitewater frame is advected from the one before it,
//!    so chunks could only run one after the other, and the stage already resumes from its
//!    last current file when the task is requeued.
//! 4. `assemble` (when a Blender program is given): the import script builds `OUT/NAME.blend`
//!    from the meshes (and the whitewater, when there is some), after every mesh task and the
//!    whitewater job succeeded.
//!
//! A study becomes `variants`, an array with one `rankine study STUDY -o OUT --variant NAME`
//! task per variant, and `charts`, `rankine study STUDY -o OUT --charts-only` after all of them.

use super::{absolute, FarmError};
use crate::pipeline::{KernelShape, MeshOptions, Pipeline};
use crate::scene::Scene;
use crate::study::{self, Study};
use crate::whitewater::WhitewaterParams;
use std::path::{Path, PathBuf};

/// Resident memory per particle (fluid and boundary) of a simulation, with a safety factor:
/// measured 1.8 kB per particle (peak RSS of `rankine simulate` on the default shot at
/// resolution 1 and 2, 11,302 and 64,034 particles, 21 MB and 115 MB), requested as 4 kB.
const SIM_BYTES_PER_PARTICLE: f64 = 4096.0;
/// Resident memory per fluid particle of a meshing task: measured 1.0 kB (28 MB and 62 MB
/// meshing the same two caches, anisotropic kernels), requested as 4 kB.
const MESH_BYTES_PER_PARTICLE: f64 = 4096.0;
/// Resident memory per fluid particle of the whitewater task, with a safety factor: the stage
/// holds two fluid frames with their grids (measured 10.8 MB peak RSS on the 22,500-particle
/// reference dam break with a few hundred diffuse particles, BENCHMARKS.md), requested as 4 kB.
const WHITEWATER_BYTES_PER_PARTICLE: f64 = 4096.0;
/// Memory every task gets on top (MB): the binary, thread stacks, file buffers.
const BASE_MEMORY_MB: u64 = 512;

/// What is being farmed.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Kind {
    /// A shot: simulate, mesh, assemble.
    Pipeline,
    /// A study: variants, charts.
    Study,
}

/// Resources a job asks for.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Resources {
    /// CPU cores per task.
    pub cpus: usize,
    /// Memory per task (MB).
    pub mem_mb: u64,
    /// Wall-time limit per task, in the scheduler's `[D-]HH:MM:SS` form.
    pub time: String,
}

/// One task: a command line and what it covers.
#[derive(Clone, Debug, PartialEq)]
pub struct Task {
    /// Human-readable scope ("frames 0..16", "variant beta0").
    pub label: String,
    /// The command, program first.
    pub argv: Vec<String>,
    /// Frame range (inclusive) of a mesh task.
    pub frames: Option<(u64, u64)>,
}

/// One job: a single task, or an array of tasks sharing resources.
#[derive(Clone, Debug, PartialEq)]
pub struct Job {
    /// Short name: simulate, mesh, assemble, variants, charts.
    pub name: String,
    /// Resources per task.
    pub resources: Resources,
    /// The tasks; more than one makes an array.
    pub tasks: Vec<Task>,
    /// Indices (into [`Plan::jobs`]) of the jobs that must succeed first.
    pub after: Vec<usize>,
}

impl Job {
    /// True when the job is an array of tasks.
    pub fn is_array(&self) -> bool {
        self.tasks.len() > 1
    }
}

/// A whole farm run.
#[derive(Clone, Debug, PartialEq)]
pub struct Plan {
    /// Pipeline or study.
    pub kind: Kind,
    /// The pipeline or study file (absolute).
    pub source: PathBuf,
    /// Shot or study name.
    pub name: String,
    /// Output folder (absolute).
    pub output: PathBuf,
    /// The `rankine` binary every task runs (absolute).
    pub binary: PathBuf,
    /// Last frame of the shot, or of each variant in order.
    pub last_frames: Vec<(String, u64)>,
    /// Estimated peak particle count (fluid, including what emitters add, plus boundary).
    pub particles: u64,
    /// Jobs in submission order (dependencies point backwards).
    pub jobs: Vec<Job>,
    /// Files the jobs need beside the scripts: (path, contents).
    pub files: Vec<(PathBuf, String)>,
    /// A shot's `[mesh]` settings (None for a study), recorded so that `farm status` can tell
    /// meshes made with other settings.
    pub mesh: Option<MeshOptions>,
    /// A shot's `[whitewater]` settings, when it has some (recorded like `mesh`).
    pub whitewater: Option<WhitewaterParams>,
}

impl Plan {
    /// `OUT/farm`: scripts, logs, `jobs.json`.
    pub fn farm_dir(&self) -> PathBuf {
        self.output.join("farm")
    }
}

/// Options of a farm submission.
#[derive(Clone, Debug)]
pub struct PlanOptions {
    /// The `rankine` binary the tasks run (absolute).
    pub binary: PathBuf,
    /// Cores per task (also each task's `--threads`).
    pub cpus: usize,
    /// Frames per mesh task.
    pub chunk: u64,
    /// Memory of a simulation or variant task (MB); None = estimated from the particle count.
    pub mem_mb: Option<u64>,
    /// Memory of a mesh task (MB); None = estimated from the fluid particle count.
    pub mesh_mem_mb: Option<u64>,
    /// Time limit of a simulation or variant task.
    pub time: String,
    /// Time limit of a mesh, assembly or chart task.
    pub mesh_time: String,
    /// Blender (or a Python with the `bpy` module) for the assembly job; None = no assembly.
    pub blender: Option<PathBuf>,
}

impl Default for PlanOptions {
    fn default() -> Self {
        Self {
            binary: PathBuf::from("rankine"),
            cpus: 1,
            chunk: 10,
            mem_mb: None,
            mesh_mem_mb: None,
            time: "1-00:00:00".into(),
            mesh_time: "04:00:00".into(),
            blender: None,
        }
    }
}

/// The pipeline-or-study decision: a study lists `[[variant]]` tables.
pub fn kind_of(path: &Path) -> Result<Kind, FarmError> {
    let text = std::fs::read_to_string(path).map_err(|source| FarmError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    let table: toml::Table = toml::from_str(&text).map_err(|e| FarmError::Invalid {
        path: path.to_path_buf(),
        message: format!("not a TOML file: {}", e.message()),
        fix: "pass a pipeline (pipelines/*.toml) or a study (pipelines/studies/*.toml)".into(),
    })?;
    Ok(if table.contains_key("variant") {
        Kind::Study
    } else {
        Kind::Pipeline
    })
}

/// Plans the farm run of a pipeline or study file.
pub fn plan(path: &Path, opts: &PlanOptions) -> Result<Plan, FarmError> {
    check_options(opts)?;
    let source = std::fs::canonicalize(path).map_err(|source| FarmError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    let plan = match kind_of(&source)? {
        Kind::Pipeline => plan_pipeline(&source, opts)?,
        Kind::Study => plan_study(&source, opts)?,
    };
    // `#SBATCH` directives are one line each and are not shell-quoted by Slurm: a folder whose
    // name holds a newline would end a directive and start a command.
    for (what, p) in [
        ("the output folder", &plan.output),
        ("the pipeline or study file", &plan.source),
        ("the rankine binary", &plan.binary),
    ] {
        if p.to_string_lossy().chars().any(char::is_control) {
            return Err(FarmError::Invalid {
                path: p.clone(),
                message: format!("{what} has a control character (e.g. a newline) in its path"),
                fix: "rename it without control characters".into(),
            });
        }
    }
    Ok(plan)
}

fn check_options(opts: &PlanOptions) -> Result<(), FarmError> {
    let bad = |message: String, fix: &str| FarmError::Invalid {
        path: PathBuf::from("rankine farm"),
        message,
        fix: fix.into(),
    };
    if opts.cpus == 0 {
        return Err(bad("--cpus 0".into(), "ask for at least 1 core per task"));
    }
    if opts.chunk == 0 {
        return Err(bad(
            "--chunk 0".into(),
            "give at least 1 frame per mesh task",
        ));
    }
    for (flag, t) in [("--time", &opts.time), ("--mesh-time", &opts.mesh_time)] {
        if !valid_time(t) {
            return Err(bad(
                format!("{flag} `{t}` is not a time limit"),
                "use MM, HH:MM:SS or D-HH:MM:SS (e.g. 04:00:00 or 1-00:00:00)",
            ));
        }
    }
    for (flag, m) in [("--mem", opts.mem_mb), ("--mesh-mem", opts.mesh_mem_mb)] {
        if m == Some(0) {
            return Err(bad(format!("{flag} 0"), "ask for memory in MB, e.g. 4096"));
        }
    }
    Ok(())
}

/// Accepts Slurm's time forms: `M`, `M:S`, `H:M:S`, `D-H`, `D-H:M`, `D-H:M:S`.
fn valid_time(t: &str) -> bool {
    let (days, rest) = match t.split_once('-') {
        Some((d, r)) => (Some(d), r),
        None => (None, t),
    };
    let digits = |s: &str| !s.is_empty() && s.bytes().all(|b| b.is_ascii_digit());
    if days.is_some_and(|d| !digits(d)) {
        return false;
    }
    let parts: Vec<&str> = rest.split(':').collect();
    parts.len() <= 3 && parts.iter().all(|p| digits(p))
}

fn path_arg(p: &Path) -> String {
    p.to_string_lossy().into_owned()
}

fn plan_pipeline(source: &Path, opts: &PlanOptions) -> Result<Plan, FarmError> {
    let pipe = Pipeline::load(source).map_err(|e| FarmError::Invalid {
        path: e.path,
        message: e.message,
        fix: e.fix,
    })?;
    let dir = source.parent().unwrap_or(Path::new("/"));
    let scene_path =
        std::fs::canonicalize(dir.join(&pipe.scene)).map_err(|e| FarmError::Invalid {
            path: source.to_path_buf(),
            message: format!("scene `{}`: {e}", pipe.scene.display()),
            fix: "the scene path is relative to the pipeline file".into(),
        })?;
    let scene = crate::scene::load(&scene_path).map_err(|e| FarmError::Invalid {
        path: scene_path.clone(),
        message: e.to_string(),
        fix: "fix the scene before submitting it".into(),
    })?;
    let output = absolute(&pipe.output)?;
    let cache = output.join("cache");
    let meshes = output.join("meshes");
    let last = scene.last_frame();
    let (fluid, boundary) = estimate_particles(&scene, &scene_path)?;
    let mut jobs = vec![
        simulate_job(opts, &scene_path, &cache, last, fluid + boundary),
        mesh_job(opts, &pipe.mesh, &cache, &meshes, last, fluid),
    ];
    let mut files = Vec::new();
    if let Some(ww) = &pipe.whitewater {
        let config = output.join("farm").join("whitewater.toml");
        jobs.push(whitewater_job(opts, &cache, &output, &config, fluid));
        files.push((config, whitewater_config(ww)));
    }
    if let Some(blender) = &opts.blender {
        let script = output.join("farm").join("import_fluid.py");
        let blend = output.join(format!("{}.blend", scene.name));
        let after = (1..jobs.len()).collect();
        jobs.push(assemble_job(
            opts, blender, &script, &meshes, &blend, &pipe, after,
        ));
        files.push((script, crate::pipeline::IMPORT_SCRIPT.to_string()));
    }
    Ok(Plan {
        kind: Kind::Pipeline,
        source: source.to_path_buf(),
        name: scene.name.clone(),
        output,
        binary: opts.binary.clone(),
        last_frames: vec![(scene.name.clone(), last)],
        particles: fluid + boundary,
        jobs,
        files,
        mesh: Some(pipe.mesh.clone()),
        whitewater: pipe.whitewater.clone(),
    })
}

/// The simulation job of a pipeline: one task, frames 0..=`last` of `scene_path` into `cache`,
/// resumed where a previous attempt stopped; memory from its `particles`.
fn simulate_job(
    opts: &PlanOptions,
    scene_path: &Path,
    cache: &Path,
    last: u64,
    particles: u64,
) -> Job {
    Job {
        name: "simulate".into(),
        resources: Resources {
            cpus: opts.cpus,
            mem_mb: opts
                .mem_mb
                .unwrap_or_else(|| memory_mb(particles, SIM_BYTES_PER_PARTICLE)),
            time: opts.time.clone(),
        },
        tasks: vec![Task {
            label: format!("frames 0..{last}"),
            argv: vec![
                path_arg(&opts.binary),
                "simulate".into(),
                path_arg(scene_path),
                "-o".into(),
                path_arg(cache),
                "--resume".into(),
                "--quiet".into(),
                "--threads".into(),
                opts.cpus.to_string(),
            ],
            frames: Some((0, last)),
        }],
        after: vec![],
    }
}

/// The `rankine mesh` flags of a pipeline's `[mesh]` settings.
fn mesh_flags(m: &MeshOptions) -> Vec<String> {
    let mut flags = vec![
        "--format".to_string(),
        m.format.ext().to_string(),
        "--kernel".into(),
        match m.kernel {
            KernelShape::Anisotropic => "anisotropic".into(),
            KernelShape::Isotropic => "isotropic".into(),
        },
        "--smoothing-length".into(),
        m.smoothing_length.to_string(),
        "--cube-size".into(),
        m.cube_size.to_string(),
        "--smoothing-iterations".into(),
        m.smoothing_iterations.to_string(),
        "--min-component-triangles".into(),
        m.min_component_triangles.to_string(),
    ];
    if let Some(iso) = m.iso {
        flags.extend(["--iso".into(), iso.to_string()]);
    }
    if m.normals {
        flags.push("--normals".into());
    }
    if !m.attributes {
        flags.push("--no-attributes".into());
    }
    flags
}

/// The meshing job of a pipeline, after the simulation: frames 0..=`last` of `cache` into
/// `meshes` in chunks of `opts.chunk` frames, one array task each; memory from the `fluid`
/// particle count.
fn mesh_job(
    opts: &PlanOptions,
    m: &MeshOptions,
    cache: &Path,
    meshes: &Path,
    last: u64,
    fluid: u64,
) -> Job {
    let flags = mesh_flags(m);
    let tasks = chunks(last, opts.chunk)
        .into_iter()
        .map(|(a, b)| {
            let mut argv = vec![
                path_arg(&opts.binary),
                "mesh".into(),
                path_arg(cache),
                "-o".into(),
                path_arg(meshes),
                "--frames".into(),
                format!("{a}..{b}"),
            ];
            argv.extend(flags.iter().cloned());
            argv.extend(["--quiet".into(), "--threads".into(), opts.cpus.to_string()]);
            Task {
                label: format!("frames {a}..{b}"),
                argv,
                frames: Some((a, b)),
            }
        })
        .collect();
    Job {
        name: "mesh".into(),
        resources: Resources {
            cpus: opts.cpus,
            mem_mb: opts
                .mesh_mem_mb
                .unwrap_or_else(|| memory_mb(fluid, MESH_BYTES_PER_PARTICLE)),
            time: opts.mesh_time.clone(),
        },
        tasks,
        after: vec![0],
    }
}

/// The whitewater job, after the simulation: one task, `rankine whitewater` over every frame of
/// `cache` into `output/whitewater` with the settings of `config`; memory from the `fluid`
/// particle count.
fn whitewater_job(
    opts: &PlanOptions,
    cache: &Path,
    output: &Path,
    config: &Path,
    fluid: u64,
) -> Job {
    Job {
        name: "whitewater".into(),
        resources: Resources {
            cpus: opts.cpus,
            mem_mb: opts
                .mesh_mem_mb
                .unwrap_or_else(|| memory_mb(fluid, WHITEWATER_BYTES_PER_PARTICLE)),
            // Sequential over the whole shot, like the simulation: its time limit.
            time: opts.time.clone(),
        },
        tasks: vec![Task {
            label: "every frame".into(),
            argv: vec![
                path_arg(&opts.binary),
                "whitewater".into(),
                path_arg(cache),
                "-o".into(),
                path_arg(output),
                "--config".into(),
                path_arg(config),
                "--quiet".into(),
                "--threads".into(),
                opts.cpus.to_string(),
            ],
            frames: None,
        }],
        after: vec![0],
    }
}

/// `OUT/farm/whitewater.toml`: the pipeline's `[whitewater]` table as submitted, so that the
/// job runs the settings of the submission even if the pipeline file is edited meanwhile.
fn whitewater_config(ww: &WhitewaterParams) -> String {
    #[derive(serde::Serialize)]
    struct File<'a> {
        whitewater: &'a WhitewaterParams,
    }
    let body = toml::to_string(&File { whitewater: ww }).expect("whitewater settings serialise");
    format!(
        "# Written by `rankine farm`: the [whitewater] settings of the submitted pipeline.\n{body}"
    )
}

/// The assembly job, after the jobs `after` (meshing and whitewater): `blender` (Blender
/// itself, or a Python with the `bpy` module) runs the import `script` on `meshes` and saves
/// `blend`.
fn assemble_job(
    opts: &PlanOptions,
    blender: &Path,
    script: &Path,
    meshes: &Path,
    blend: &Path,
    pipe: &Pipeline,
    after: Vec<usize>,
) -> Job {
    let argv = crate::pipeline::blender_argv(
        blender,
        script,
        meshes,
        blend,
        pipe.blender.as_ref(),
        pipe.preview.as_ref(),
    );
    Job {
        name: "assemble".into(),
        resources: Resources {
            cpus: 1,
            mem_mb: 4096,
            time: opts.mesh_time.clone(),
        },
        tasks: vec![Task {
            label: format!("{}", blend.display()),
            argv,
            frames: None,
        }],
        after,
    }
}

fn plan_study(source: &Path, opts: &PlanOptions) -> Result<Plan, FarmError> {
    let invalid = |e: study::StudyError| FarmError::Invalid {
        path: source.to_path_buf(),
        message: e.to_string(),
        fix: "fix the study before submitting it (rankine study checks it the same way)".into(),
    };
    let spec: Study = study::load(source).map_err(invalid)?;
    let output = absolute(&spec.output_dir())?;
    let bin = path_arg(&opts.binary);
    let threads = opts.cpus.to_string();
    let mut last_frames = Vec::new();
    let mut peak = 0u64;
    let mut tasks = Vec::new();
    for v in &spec.variants {
        let scene = spec.variant_scene(v, source).map_err(invalid)?;
        let (fluid, boundary) = estimate_particles(&scene, &spec.scene_path())?;
        peak = peak.max(fluid + boundary);
        last_frames.push((v.name.clone(), scene.last_frame()));
        tasks.push(Task {
            label: format!("variant {}", v.name),
            argv: vec![
                bin.clone(),
                "study".into(),
                path_arg(source),
                "-o".into(),
                path_arg(&output),
                "--variant".into(),
                v.name.clone(),
                "--quiet".into(),
                "--threads".into(),
                threads.clone(),
            ],
            frames: None,
        });
    }
    let jobs = vec![
        Job {
            name: "variants".into(),
            resources: Resources {
                cpus: opts.cpus,
                mem_mb: opts
                    .mem_mb
                    .unwrap_or_else(|| memory_mb(peak, SIM_BYTES_PER_PARTICLE)),
                time: opts.time.clone(),
            },
            tasks,
            after: vec![],
        },
        Job {
            name: "charts".into(),
            resources: Resources {
                cpus: opts.cpus,
                mem_mb: opts
                    .mesh_mem_mb
                    .unwrap_or_else(|| memory_mb(peak, MESH_BYTES_PER_PARTICLE)),
                time: opts.mesh_time.clone(),
            },
            tasks: vec![Task {
                label: "study.csv and charts".into(),
                argv: vec![
                    bin,
                    "study".into(),
                    path_arg(source),
                    "-o".into(),
                    path_arg(&output),
                    "--charts-only".into(),
                    "--quiet".into(),
                    "--threads".into(),
                    threads,
                ],
                frames: None,
            }],
            after: vec![0],
        },
    ];
    Ok(Plan {
        kind: Kind::Study,
        source: source.to_path_buf(),
        name: spec.name.clone(),
        output,
        binary: opts.binary.clone(),
        last_frames,
        particles: peak,
        jobs,
        files: Vec::new(),
        mesh: None,
        whitewater: None,
    })
}

/// Inclusive frame chunks of at most `chunk` frames covering `0..=last`.
pub fn chunks(last: u64, chunk: u64) -> Vec<(u64, u64)> {
    let chunk = chunk.max(1);
    (0..=last / chunk)
        .map(|k| (k * chunk, ((k + 1) * chunk - 1).min(last)))
        .filter(|(a, _)| *a <= last)
        .collect()
}

fn memory_mb(particles: u64, bytes_per_particle: f64) -> u64 {
    BASE_MEMORY_MB + (particles as f64 * bytes_per_particle / (1 << 20) as f64).ceil() as u64
}

/// (fluid, boundary) particle counts: the scene seeded as the simulation seeds it, plus what its
/// emitters add over the whole run.
fn estimate_particles(scene: &Scene, scene_path: &Path) -> Result<(u64, u64), FarmError> {
    let world = crate::scene::Assets::load(scene)
        .map_err(crate::sim::BuildError::from)
        .and_then(|assets| crate::sim::World::with_assets(scene, &assets))
        .map_err(|e| FarmError::Invalid {
            path: scene_path.to_path_buf(),
            message: e.to_string(),
            fix: "fix the scene before submitting it".into(),
        })?;
    let r = scene.particle_radius;
    let particle_volume = (2.0 * r).powi(3);
    let emitted: f64 = scene
        .emitter
        .iter()
        .map(|e| {
            crate::sim::emitters::Nozzle::new(e, r).volume_between(0.0, scene.output.end_time)
                / particle_volume
        })
        .sum();
    Ok((
        world.particle_count() as u64 + emitted.ceil() as u64,
        world.boundary.len() as u64,
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn chunks_cover_every_frame_once() {
        for last in [0u64, 1, 9, 10, 11, 50, 99] {
            for chunk in [1u64, 3, 10, 17, 200] {
                let c = chunks(last, chunk);
                let mut next = 0;
                for &(a, b) in &c {
                    assert_eq!(a, next, "last {last} chunk {chunk}: {c:?}");
                    assert!(b >= a && b - a < chunk);
                    next = b + 1;
                }
                assert_eq!(next, last + 1, "last {last} chunk {chunk}: {c:?}");
            }
        }
    }

    #[test]
    fn time_limits() {
        for ok in ["30", "04:00:00", "1-00:00:00", "2-12", "90:00"] {
            assert!(valid_time(ok), "{ok}");
        }
        for bad in ["", "4h", "1-", "1:2:3:4", "-5", "a-01:00"] {
            assert!(!valid_time(bad), "{bad}");
        }
    }
}
