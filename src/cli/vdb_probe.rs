//! VDB files are read by vdb-rs, which sizes some buffers from counts in the file before it reads
//! them: a damaged file can ask for gigabytes (measured: 4.2 GB for a 211 kB level set with five
//! changed bytes, `tests/fuzz_readers.rs`), and an allocation failure aborts the process. So the
//! CLI reads every VDB file of a scene once in a child process (`rankine probe-vdb`, hidden) whose
//! address space is capped at what the file can justify; a child that dies turns into a clear
//! refusal naming the file. `simulate`, `run` and `study` probe before they start. The library
//! itself cannot fork the binary, so library callers read VDB files directly (see
//! `rankine::io::vdb`).

use anyhow::Context;
use rankine::scene::{Boundary, Scene};
use std::os::unix::process::CommandExt;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};

/// `rankine probe-vdb PATH [GRID]`: reads the grid and exits 0, or 1 with the reader's error.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// VDB file.
    path: PathBuf,
    /// Grid name (default: the file's only grid).
    grid: Option<String>,
}

/// The child's side.
pub fn run(args: Args) -> anyhow::Result<()> {
    rankine::io::vdb::read_voxels(&args.path, args.grid.as_deref())?;
    Ok(())
}

/// Address-space cap of the probe (bytes): 64 times the file plus 1 GB for the process itself.
fn cap(path: &Path) -> u64 {
    let len = std::fs::metadata(path).map_or(0, |m| m.len());
    len.saturating_mul(64).saturating_add(1 << 30)
}

/// Probes every VDB solid of `scene` (read from `scene_path`, named in the error) in a capped
/// child process.
pub fn check(scene: &Scene, scene_path: &Path) -> anyhow::Result<()> {
    let exe = std::env::current_exe().context("locating the rankine binary")?;
    for (i, b) in scene.boundary.iter().enumerate() {
        let Boundary::Vdb(v) = b else { continue };
        let path = rankine::scene::asset_path(&scene.base_dir, &v.path);
        if !path.is_file() {
            continue; // the loader reports a missing file with its own message
        }
        let limit = cap(&path);
        let mut cmd = Command::new(&exe);
        cmd.arg("--log").arg("error").arg("probe-vdb").arg(&path);
        if let Some(g) = &v.grid {
            cmd.arg(g);
        }
        cmd.stdout(Stdio::null()).stderr(Stdio::null());
        // SAFETY: setrlimit is async-signal-safe; nothing else runs between fork and exec.
        unsafe {
            cmd.pre_exec(move || {
                let r = libc::rlimit {
                    rlim_cur: limit as libc::rlim_t,
                    rlim_max: limit as libc::rlim_t,
                };
                if libc::setrlimit(libc::RLIMIT_AS, &r) != 0 {
                    return Err(std::io::Error::last_os_error());
                }
                Ok(())
            });
        }
        let status = cmd.status().context("starting the VDB probe")?;
        // A readable file, or one the reader refuses with an error (reported by the loader with
        // its full message): only a child killed or aborted by the cap is refused here.
        if status.code().is_none() || status.code() == Some(134) {
            anyhow::bail!(
                "{}: boundary[{i}]: {}: the VDB reader asked for more memory than a {}-byte file can hold ({} MB cap), so the file is damaged. Fix: re-export the level set from its source (Houdini, Blender, pyopenvdb)",
                scene_path.display(),
                path.display(),
                std::fs::metadata(&path).map_or(0, |m| m.len()),
                limit >> 20
            );
        }
    }
    Ok(())
}
