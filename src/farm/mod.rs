//! Render-farm submission: a shot or a study as scheduler jobs.
//!
//! * [`plan`] turns a pipeline or a study into a [`plan::Plan`]: jobs, job arrays, dependencies
//!   and resource requests, with the exact `rankine` command line of every task. It knows no
//!   scheduler.
//! * [`slurm`] renders a plan as sbatch scripts in `OUT/farm/`, submits them with `sbatch` and
//!   records the job ids in `OUT/farm/jobs.json`.
//! * [`status`] reads an output folder (and `jobs.json` when present) and reports which frames
//!   and variants are done, without asking the scheduler.
//!
//! The contract with any scheduler is the chunking: one `rankine simulate --resume` job, then
//! independent `rankine mesh --frames A..B` chunks once it succeeded, then optional assembly;
//! for a study, one `rankine study --variant NAME` task per variant, then one `--charts-only`
//! job. Every one of these commands is idempotent (atomic outputs, finished work skipped), so a
//! requeued or preempted task continues where it stopped.

pub mod plan;
pub mod slurm;
pub mod status;

use std::path::PathBuf;

/// A farm request cannot be planned, submitted or reported.
#[derive(Debug, thiserror::Error)]
pub enum FarmError {
    /// Another submission writes the farm folder.
    #[error(transparent)]
    Lock(#[from] crate::lock::LockError),
    /// The pipeline, study or scene is invalid, or an option is impossible.
    #[error("{}: {message}\n  fix: {fix}", path.display())]
    Invalid {
        /// File (or folder) concerned.
        path: PathBuf,
        /// What is wrong.
        message: String,
        /// How to fix it.
        fix: String,
    },
    /// A file could not be read or written.
    #[error("{}: {source}", path.display())]
    Io {
        /// File concerned.
        path: PathBuf,
        /// Cause.
        source: std::io::Error,
    },
    /// The scheduler refused a request or could not be run.
    #[error("{command}: {message}\n  fix: {fix}")]
    Scheduler {
        /// The command that failed.
        command: String,
        /// What it printed or why it could not start.
        message: String,
        /// How to fix it.
        fix: String,
    },
}

/// Joins `path` onto the working directory when it is relative (no symlinks resolved, the path
/// need not exist): farm scripts run on other machines and in other folders.
pub fn absolute(path: &std::path::Path) -> Result<PathBuf, FarmError> {
    std::path::absolute(path).map_err(|source| FarmError::Io {
        path: path.to_path_buf(),
        source,
    })
}
