//! `rankine farm slurm PIPELINE.toml|STUDY.toml [--partition P] [--cpus N] [--chunk FRAMES]
//! [--dry-run] [...]` and `rankine farm status OUT`.

use anyhow::Context;
use rankine::farm::plan::{self, Kind, PlanOptions};
use rankine::farm::slurm::{self, SlurmOptions};
use rankine::farm::status;
use std::path::PathBuf;

#[derive(clap::Args, Debug)]
pub struct Args {
    #[command(subcommand)]
    command: FarmCommand,
}

#[derive(clap::Subcommand, Debug)]
enum FarmCommand {
    /// Write sbatch scripts into OUT/farm/ and submit them: a shot as simulate -> mesh chunks
    /// (and whitewater, when the pipeline has a [whitewater] table) (-> Blender assembly), a
    /// study as one array task per variant -> charts.
    Slurm(SlurmArgs),
    /// Report which frames, meshes and variants of an output folder are done (no scheduler
    /// needed).
    Status(StatusArgs),
}

#[derive(clap::Args, Debug)]
struct SlurmArgs {
    /// A pipeline (pipelines/*.toml) or a study (pipelines/studies/*.toml).
    file: PathBuf,
    /// Slurm partition (default: the cluster's default partition).
    #[arg(long)]
    partition: Option<String>,
    /// Cores per task, also each task's --threads (default: the cores of this machine).
    #[arg(long)]
    cpus: Option<usize>,
    /// Frames per mesh task.
    #[arg(long, default_value_t = 10)]
    chunk: u64,
    /// Memory of the simulation (or of each variant task), MB (default: estimated from the
    /// particle count, 4 kB per particle + 512 MB).
    #[arg(long)]
    mem: Option<u64>,
    /// Memory of each mesh, whitewater or chart task, MB (default: estimated, 4 kB per fluid
    /// particle + 512 MB).
    #[arg(long)]
    mesh_mem: Option<u64>,
    /// Time limit of the simulation and of the whitewater job (or of each variant task).
    #[arg(long, default_value = "1-00:00:00")]
    time: String,
    /// Time limit of each mesh, assembly or chart task.
    #[arg(long, default_value = "04:00:00")]
    mesh_time: String,
    /// Add an assembly job: this Blender (or a Python with the bpy module) imports the meshes
    /// into OUT/NAME.blend.
    #[arg(long)]
    blender: Option<PathBuf>,
    /// The rankine binary the jobs run (default: this one). Must be visible on the farm nodes.
    #[arg(long)]
    binary: Option<PathBuf>,
    /// Print the scripts and the sbatch commands; write and submit nothing.
    #[arg(long)]
    dry_run: bool,
    /// Submit even though jobs of an earlier submission to the same output are still queued.
    #[arg(long)]
    force: bool,
}

#[derive(clap::Args, Debug)]
struct StatusArgs {
    /// Output folder of a pipeline or study.
    output: PathBuf,
    /// Exit with status 1 unless everything is done.
    #[arg(long)]
    check: bool,
}

pub fn run(args: Args) -> anyhow::Result<()> {
    match args.command {
        FarmCommand::Slurm(a) => submit(a),
        FarmCommand::Status(a) => {
            let report = status::read(&a.output)?;
            print!("{report}");
            if a.check && !report.is_complete() {
                anyhow::bail!("{} is not complete", a.output.display());
            }
            Ok(())
        }
    }
}

fn submit(a: SlurmArgs) -> anyhow::Result<()> {
    let binary = match &a.binary {
        Some(b) => program(b).with_context(|| format!("--binary {}", b.display()))?,
        None => std::env::current_exe()
            .and_then(std::fs::canonicalize)
            .context("locating the rankine binary (pass --binary)")?,
    };
    let cpus = a.cpus.unwrap_or_else(|| {
        std::thread::available_parallelism()
            .map(|n| n.get())
            .unwrap_or(1)
    });
    let blender = match &a.blender {
        Some(b) => Some(program(b).with_context(|| format!("--blender {}", b.display()))?),
        None => None,
    };
    let opts = PlanOptions {
        binary,
        cpus,
        chunk: a.chunk,
        mem_mb: a.mem,
        mesh_mem_mb: a.mesh_mem,
        time: a.time.clone(),
        mesh_time: a.mesh_time.clone(),
        blender,
    };
    let plan = plan::plan(&a.file, &opts)?;
    let slurm_opts = SlurmOptions {
        partition: a.partition.clone(),
    };
    let what = match plan.kind {
        Kind::Pipeline => "pipeline",
        Kind::Study => "study",
    };
    if a.dry_run {
        print_dry_run(&plan, what, &slurm_opts);
        return Ok(());
    }
    if !a.force {
        if let Some(previous) = slurm::read_record(&plan.output)? {
            let queued = slurm::still_queued(&previous)?;
            anyhow::ensure!(
                queued.is_empty(),
                "jobs {} of an earlier submission to {} are still queued or running; wait for them (squeue -j {}), cancel them (scancel {}), or pass --force",
                queued.join(", "),
                plan.output.display(),
                queued.join(","),
                queued.join(" ")
            );
        }
    }
    let record = slurm::submit(&plan, &slurm_opts)
        .with_context(|| format!("submitting {}", plan.source.display()))?;
    print_submitted(&plan, what, &record);
    Ok(())
}

/// Prints the job scripts and the sbatch lines `--dry-run` would submit.
fn print_dry_run(plan: &plan::Plan, what: &str, slurm_opts: &SlurmOptions) {
    println!(
        "# rankine farm slurm --dry-run: {what} {}",
        plan.source.display()
    );
    let frames: Vec<String> = plan
        .last_frames
        .iter()
        .map(|(n, l)| format!("{n}: frames 0..{l}"))
        .collect();
    println!(
        "# output {}; {}; about {} particles at the peak",
        plan.output.display(),
        frames.join(", "),
        plan.particles
    );
    for (k, job) in plan.jobs.iter().enumerate() {
        println!("# ==> {}", slurm::script_path(plan, job).display());
        print!("{}", slurm::script(plan, k, slurm_opts));
    }
    for (path, text) in &plan.files {
        println!(
            "# ==> {} ({} lines, written at submission)",
            path.display(),
            text.lines().count()
        );
    }
    println!("# submission, in order ($NAME is the id sbatch printed for job NAME):");
    for (k, job) in plan.jobs.iter().enumerate() {
        println!("{}=$({})", job.name, slurm::sbatch_line(plan, k));
    }
}

/// Prints the submitted jobs and how to follow them.
fn print_submitted(plan: &plan::Plan, what: &str, record: &slurm::Record) {
    println!(
        "submitted {what} {} (output {}):",
        plan.name,
        plan.output.display()
    );
    for j in &record.jobs {
        let mut line = format!("  {:<9} job {}", j.name, j.id);
        if j.tasks > 1 {
            line.push_str(&format!(" (array of {})", j.tasks));
        }
        if !j.after.is_empty() {
            line.push_str(&format!(", after {}", j.after.join(", ")));
        }
        println!("{line}");
    }
    let ids: Vec<&str> = record.jobs.iter().map(|j| j.id.as_str()).collect();
    println!(
        "watch:    squeue -j {}   (one job: scontrol show job {})",
        ids.join(","),
        ids.last().copied().unwrap_or("")
    );
    println!("logs:     {}", plan.farm_dir().join("logs").display());
    println!(
        "progress: {} farm status {}",
        plan.binary.display(),
        plan.output.display()
    );
    println!("resume:   run this command again; finished frames and variants are skipped");
}

/// The absolute, canonical path of an executable: a bare name is looked up on PATH, a path is
/// taken as it is. Farm nodes run exactly this file.
pub(super) fn program(name: &std::path::Path) -> anyhow::Result<PathBuf> {
    use std::os::unix::fs::PermissionsExt;
    let executable = |p: &std::path::Path| {
        std::fs::metadata(p).is_ok_and(|m| m.is_file() && m.permissions().mode() & 0o111 != 0)
    };
    let found = if name.components().count() > 1 {
        Some(name.to_path_buf()).filter(|p| executable(p))
    } else {
        std::env::var_os("PATH").and_then(|paths| {
            std::env::split_paths(&paths)
                .map(|d| d.join(name))
                .find(|p| executable(p))
        })
    };
    let found = found.ok_or_else(|| {
        anyhow::anyhow!(
            "not an executable file (a bare name is looked up on PATH); give its full path"
        )
    })?;
    // Absolute, but symbolic links kept: a venv's `python` links to the base interpreter, and
    // only through the link does it find the venv's packages (bpy).
    Ok(std::path::absolute(&found)?)
}
