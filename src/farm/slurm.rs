//! Slurm: a [`Plan`] as sbatch scripts in `OUT/farm/`, submitted in order with `afterok`
//! dependencies, the job ids recorded in `OUT/farm/jobs.json`.
//!
//! Every script
//! * names the exact `rankine` binary and only absolute paths, so a farm node runs the same
//!   build on the same files wherever the job was submitted from;
//! * asks for its resources explicitly (`--cpus-per-task`, `--mem`, `--time`);
//! * is requeue-safe (`--requeue`, logs opened in append mode) and `exec`s its command, so the
//!   scheduler's SIGTERM reaches rankine itself: a simulation finishes the frame in progress and
//!   exits with status 143, and the requeued job resumes from that frame;
//! * asks for SIGTERM two minutes before its time limit (`--signal=B:TERM@120`), so a job that
//!   runs out of time also stops on a complete frame. Slurm does not requeue a job at its time
//!   limit: it ends as failed, its dependants are cancelled, and submitting again resumes it;
//! * when it waits for other jobs, is cancelled if one of them fails (`--kill-on-invalid-dep`),
//!   so no mesh is made from a broken cache.

use super::plan::{Job, Kind, Plan};
use super::FarmError;
use std::path::{Path, PathBuf};
use std::process::Command;

/// Slurm-specific settings.
#[derive(Clone, Debug, Default)]
pub struct SlurmOptions {
    /// Partition (`--partition`); None = the cluster's default.
    pub partition: Option<String>,
}

/// `OUT/farm/NAME.sbatch`.
pub fn script_path(plan: &Plan, job: &Job) -> PathBuf {
    plan.farm_dir().join(format!("{}.sbatch", job.name))
}

/// `s` for a `#` comment line of a script: control characters (a newline would end the comment
/// and start a command) become `?`.
fn comment_text(s: &str) -> String {
    s.chars()
        .map(|c| if c.is_control() { '?' } else { c })
        .collect()
}

/// `s` as a Slurm job name: letters, digits and `_-.` kept, anything else `_`, so that the
/// `#SBATCH` line holds one token whatever a scene or study is called.
fn safe_name(s: &str) -> String {
    s.chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || "_-.".contains(c) {
                c
            } else {
                '_'
            }
        })
        .collect()
}

/// Quotes `s` for a POSIX shell (unchanged when it needs no quoting).
pub fn sh_quote(s: &str) -> String {
    let safe = |c: char| c.is_ascii_alphanumeric() || "_./:=@%+-,".contains(c);
    if !s.is_empty() && s.chars().all(safe) {
        s.to_string()
    } else {
        format!("'{}'", s.replace('\'', r"'\''"))
    }
}

fn command_line(argv: &[String]) -> String {
    argv.iter()
        .map(|a| sh_quote(a))
        .collect::<Vec<_>>()
        .join(" ")
}

/// The sbatch script of job `index` of `plan`.
pub fn script(plan: &Plan, index: usize, opts: &SlurmOptions) -> String {
    let job = &plan.jobs[index];
    let logs = plan.farm_dir().join("logs");
    let what = match plan.kind {
        Kind::Pipeline => "pipeline",
        Kind::Study => "study",
    };
    let mut s = String::new();
    s.push_str("#!/bin/bash\n");
    s.push_str(&format!(
        "# rankine farm: job `{}` of {what} {}\n",
        comment_text(&job.name),
        comment_text(&plan.source.to_string_lossy())
    ));
    s.push_str(&format!(
        "# Written by rankine {} ({}). Safe to requeue: outputs are atomic and finished work is skipped.\n",
        env!("CARGO_PKG_VERSION"),
        comment_text(&plan.binary.to_string_lossy())
    ));
    let mut directive = |d: String| s.push_str(&format!("#SBATCH {d}\n"));
    directive(format!(
        "--job-name={}",
        safe_name(&format!("rankine-{}-{}", plan.name, job.name))
    ));
    if let Some(p) = &opts.partition {
        directive(format!("--partition={}", sh_quote(p)));
    }
    directive(format!("--cpus-per-task={}", job.resources.cpus));
    directive("--ntasks=1".into());
    directive(format!("--mem={}M", job.resources.mem_mb));
    directive(format!("--time={}", job.resources.time));
    // Slurm expands %j, %a, ... in --output: a literal % in the folder must be doubled.
    let log_dir = logs.to_string_lossy().replace('%', "%%");
    if job.is_array() {
        directive(format!("--array=0-{}", job.tasks.len() - 1));
        directive(format!(
            "--output={}",
            sh_quote(&format!("{log_dir}/{}_%a.log", job.name))
        ));
    } else {
        directive(format!(
            "--output={}",
            sh_quote(&format!("{log_dir}/{}.log", job.name))
        ));
    }
    directive("--open-mode=append".into());
    directive("--requeue".into());
    directive("--signal=B:TERM@120".into());
    directive(format!(
        "--chdir={}",
        sh_quote(&plan.output.to_string_lossy())
    ));
    if !job.after.is_empty() {
        directive("--kill-on-invalid-dep=yes".into());
    }
    s.push_str("set -eu\n");
    s.push_str(
        "echo \"rankine farm: job ${SLURM_JOB_ID:-?} task ${SLURM_ARRAY_TASK_ID:-0} on $(hostname) at $(date -u +%FT%TZ) (restart ${SLURM_RESTART_COUNT:-0})\"\n",
    );
    if job.is_array() {
        s.push_str("case \"${SLURM_ARRAY_TASK_ID:?not an array task}\" in\n");
        for (k, t) in job.tasks.iter().enumerate() {
            s.push_str(&format!("  {k}) # {}\n", comment_text(&t.label)));
            s.push_str(&format!("    exec {} ;;\n", command_line(&t.argv)));
        }
        s.push_str(
            "  *) echo \"rankine farm: no task ${SLURM_ARRAY_TASK_ID} in this job\" >&2; exit 2 ;;\nesac\n",
        );
    } else {
        s.push_str(&format!("# {}\n", comment_text(&job.tasks[0].label)));
        s.push_str(&format!("exec {}\n", command_line(&job.tasks[0].argv)));
    }
    s
}

/// The `sbatch` command of job `index`, with `$name` standing for the ids of the jobs it waits
/// for (what `--dry-run` prints).
pub fn sbatch_line(plan: &Plan, index: usize) -> String {
    let job = &plan.jobs[index];
    let ids: Vec<String> = job
        .after
        .iter()
        .map(|&d| format!("${}", plan.jobs[d].name))
        .collect();
    sbatch_argv(&script_path(plan, job), &ids).join(" ")
}

fn sbatch_argv(script: &Path, after: &[String]) -> Vec<String> {
    let mut argv = vec!["sbatch".to_string(), "--parsable".into()];
    if !after.is_empty() {
        argv.push(format!("--dependency=afterok:{}", after.join(":")));
    }
    argv.push(script.to_string_lossy().into_owned());
    argv
}

/// A submitted job.
#[derive(Clone, Debug, serde::Serialize, serde::Deserialize, PartialEq)]
pub struct SubmittedJob {
    /// Job name in the plan.
    pub name: String,
    /// Slurm job id (of the array, for an array).
    pub id: String,
    /// Number of tasks (array size).
    pub tasks: usize,
    /// The script.
    pub script: PathBuf,
    /// Names of the jobs it waits for.
    pub after: Vec<String>,
    /// What each task covers.
    pub labels: Vec<String>,
}

/// `OUT/farm/jobs.json`: what was submitted, for `rankine farm status` and for refusing a second
/// submission while the first is still queued.
#[derive(Clone, Debug, serde::Serialize, serde::Deserialize, PartialEq)]
pub struct Record {
    /// Pipeline or study.
    pub kind: Kind,
    /// The pipeline or study file.
    pub source: PathBuf,
    /// Shot or study name.
    pub name: String,
    /// Output folder.
    pub output: PathBuf,
    /// Binary the tasks run.
    pub binary: PathBuf,
    /// Submission time (seconds since the Unix epoch).
    pub submitted_unix: u64,
    /// Last frame of the shot, or of each variant.
    pub last_frames: Vec<(String, u64)>,
    /// The jobs in submission order.
    pub jobs: Vec<SubmittedJob>,
    /// A shot's `[mesh]` settings, against which `farm status` checks the meshes (absent in
    /// records written before it was kept, and for studies).
    #[serde(default)]
    pub mesh: Option<crate::pipeline::MeshOptions>,
    /// A shot's `[whitewater]` settings, against which `farm status` checks the whitewater
    /// frames (absent without a whitewater job).
    #[serde(default)]
    pub whitewater: Option<crate::whitewater::WhitewaterParams>,
}

/// `OUT/farm/jobs.json`.
pub fn record_path(output: &Path) -> PathBuf {
    output.join("farm").join("jobs.json")
}

/// Reads `OUT/farm/jobs.json`, None when there is none.
pub fn read_record(output: &Path) -> Result<Option<Record>, FarmError> {
    let path = record_path(output);
    match std::fs::read_to_string(&path) {
        Ok(text) => serde_json::from_str(&text)
            .map(Some)
            .map_err(|e| FarmError::Invalid {
                path: path.clone(),
                message: format!("not a rankine farm record: {e}"),
                fix: "delete the file; it is rewritten at the next submission".into(),
            }),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(None),
        Err(source) => Err(FarmError::Io { path, source }),
    }
}

fn run(argv: &[String]) -> Result<String, FarmError> {
    let command = argv.join(" ");
    let out = Command::new(&argv[0])
        .args(&argv[1..])
        .output()
        .map_err(|e| FarmError::Scheduler {
            command: command.clone(),
            message: format!("cannot run `{}`: {e}", argv[0]),
            fix: "install Slurm's client commands (sbatch, squeue, scancel) on this machine and put them on PATH".into(),
        })?;
    if !out.status.success() {
        return Err(FarmError::Scheduler {
            command,
            message: format!(
                "{} ({})",
                String::from_utf8_lossy(&out.stderr).trim(),
                out.status
            ),
            fix: "check the partition and resource requests against `sinfo` and `scontrol show partition`".into(),
        });
    }
    Ok(String::from_utf8_lossy(&out.stdout).into_owned())
}

/// Ids of the jobs of an earlier submission that Slurm still lists (pending or running).
pub fn still_queued(record: &Record) -> Result<Vec<String>, FarmError> {
    let listed = run(&["squeue".into(), "-h".into(), "-o".into(), "%F".into()])?;
    let listed: std::collections::HashSet<&str> = listed.lines().map(str::trim).collect();
    Ok(record
        .jobs
        .iter()
        .filter(|j| listed.contains(j.id.as_str()))
        .map(|j| j.id.clone())
        .collect())
}

fn write(path: &Path, text: &str) -> Result<(), FarmError> {
    crate::cache::atomic::write_bytes(path, text.as_bytes()).map_err(|source| FarmError::Io {
        path: path.to_path_buf(),
        source,
    })
}

/// Writes the scripts and submits them in order; returns the record (also saved as
/// `OUT/farm/jobs.json`). When a submission fails, the jobs already submitted are cancelled.
pub fn submit(plan: &Plan, opts: &SlurmOptions) -> Result<Record, FarmError> {
    let farm = plan.farm_dir();
    let _lock = crate::lock::OutputLock::exclusive(&farm)?;
    let logs = farm.join("logs");
    std::fs::create_dir_all(&logs).map_err(|source| FarmError::Io {
        path: logs.clone(),
        source,
    })?;
    for (path, text) in &plan.files {
        write(path, text)?;
    }
    for (k, job) in plan.jobs.iter().enumerate() {
        write(&script_path(plan, job), &script(plan, k, opts))?;
    }
    let mut jobs: Vec<SubmittedJob> = Vec::new();
    for job in &plan.jobs {
        let after: Vec<String> = job.after.iter().map(|&d| jobs[d].id.clone()).collect();
        let script = script_path(plan, job);
        let out = match run(&sbatch_argv(&script, &after)) {
            Ok(out) => out,
            Err(e) => {
                cancel(&jobs);
                return Err(e);
            }
        };
        // --parsable prints `id` or `id;cluster`.
        let id = out
            .lines()
            .next()
            .and_then(|l| l.split(';').next())
            .map(str::trim)
            .filter(|id| !id.is_empty() && id.bytes().all(|b| b.is_ascii_digit()));
        let Some(id) = id else {
            cancel(&jobs);
            return Err(FarmError::Scheduler {
                command: format!("sbatch --parsable {}", script.display()),
                message: format!("printed no job id: `{}`", out.trim()),
                fix: "check that sbatch is Slurm's".into(),
            });
        };
        jobs.push(SubmittedJob {
            name: job.name.clone(),
            id: id.to_string(),
            tasks: job.tasks.len(),
            script,
            after: job
                .after
                .iter()
                .map(|&d| plan.jobs[d].name.clone())
                .collect(),
            labels: job.tasks.iter().map(|t| t.label.clone()).collect(),
        });
    }
    let record = Record {
        kind: plan.kind,
        source: plan.source.clone(),
        name: plan.name.clone(),
        output: plan.output.clone(),
        binary: plan.binary.clone(),
        submitted_unix: std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map(|d| d.as_secs())
            .unwrap_or(0),
        last_frames: plan.last_frames.clone(),
        jobs,
        mesh: plan.mesh.clone(),
        whitewater: plan.whitewater.clone(),
    };
    let json = serde_json::to_string_pretty(&record).expect("a record serialises");
    if let Err(e) = write(&record_path(&plan.output), &json) {
        // Unrecorded jobs could not be watched or guarded against a second submission.
        cancel(&record.jobs);
        return Err(e);
    }
    Ok(record)
}

fn cancel(jobs: &[SubmittedJob]) {
    if jobs.is_empty() {
        return;
    }
    let mut argv = vec!["scancel".to_string()];
    argv.extend(jobs.iter().map(|j| j.id.clone()));
    if let Err(e) = run(&argv) {
        log::warn!("could not cancel the jobs submitted so far: {e}");
    }
}
