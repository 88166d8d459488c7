//! Running a command as a measured child process, shared by the benchmarks that time whole
//! `rankine` stages (and peers) from the outside. Each benchmark includes this file as its own
//! module and uses only part of it.
#![allow(dead_code)]

use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Instant;

/// A benchmark's setting: `--rounds N` and `--threads T` from the command line (defaults 2, 2),
/// the repository root, the scratch folder `target/bench/NAME` (created) and the release
/// binary, which must have been built.
pub struct Setup {
    pub args: Vec<String>,
    pub rounds: usize,
    pub threads: usize,
    pub root: &'static Path,
    pub dir: PathBuf,
    pub bin: PathBuf,
}

impl Setup {
    pub fn new(name: &str) -> Self {
        let args: Vec<String> = std::env::args().collect();
        let arg = |name: &str, default: usize| {
            flag(&args, name).map_or(default, |v| v.parse().expect("a count"))
        };
        let (rounds, threads) = (arg("--rounds", 2), arg("--threads", 2));
        let root = Path::new(env!("CARGO_MANIFEST_DIR"));
        let dir = root.join("target/bench").join(name);
        std::fs::create_dir_all(&dir).unwrap();
        let bin = root.join("target/release/rankine");
        assert!(
            bin.exists(),
            "build the binary first: cargo build --release"
        );
        Self {
            args,
            rounds,
            threads,
            root,
            dir,
            bin,
        }
    }
}

/// The value after `name` on the command line `args` (`--rounds 3` gives "3"), if it is there.
pub fn flag<'a>(args: &'a [String], name: &str) -> Option<&'a str> {
    args.iter()
        .position(|a| a == name)
        .and_then(|i| args.get(i + 1))
        .map(String::as_str)
}

/// One run of a child process.
pub struct Measure {
    /// Wall time (s).
    pub wall: f64,
    /// User + system CPU time (s).
    pub cpu: f64,
    /// Peak resident memory (MB).
    pub rss_mb: f64,
    /// What the run produced, counted by the caller (triangles, particles).
    pub count: u64,
    /// The child's standard output and error.
    pub stdout: String,
    pub stderr: String,
}

/// Runs `cmd` to completion (panicking if it fails) and measures it. Wall time is taken here;
/// CPU time and peak RSS come from `wait4`, the only portable way to get a child's own
/// resource usage (std's `Child::wait` does not report it).
// The child is reaped by `wait4` below.
#[allow(clippy::zombie_processes)]
pub fn run(cmd: &mut Command) -> Measure {
    let t = Instant::now();
    let mut child = cmd
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .expect("spawn");
    // The pipes are drained while the child runs: a child that fills one (64 KB) would
    // otherwise block on it and never exit.
    let drain = |pipe: Option<Box<dyn std::io::Read + Send>>| {
        std::thread::spawn(move || {
            let mut text = String::new();
            if let Some(mut p) = pipe {
                let _ = p.read_to_string(&mut text);
            }
            text
        })
    };
    let stdout = drain(child.stdout.take().map(|p| Box::new(p) as _));
    let stderr = drain(child.stderr.take().map(|p| Box::new(p) as _));
    let pid = child.id() as libc::pid_t;
    let mut status = 0;
    // SAFETY: rusage is plain data filled by the kernel; pid is our child.
    let mut ru: libc::rusage = unsafe { std::mem::zeroed() };
    let r = unsafe { libc::wait4(pid, &mut status, 0, &mut ru) };
    let stdout = stdout.join().expect("the stdout reader");
    let stderr = stderr.join().expect("the stderr reader");
    assert!(
        r == pid && libc::WIFEXITED(status) && libc::WEXITSTATUS(status) == 0,
        "{cmd:?} failed: {stderr}"
    );
    let tv = |t: libc::timeval| t.tv_sec as f64 + t.tv_usec as f64 * 1e-6;
    Measure {
        wall: t.elapsed().as_secs_f64(),
        cpu: tv(ru.ru_utime) + tv(ru.ru_stime),
        rss_mb: ru.ru_maxrss as f64 / 1024.0,
        count: 0,
        stdout,
        stderr,
    }
}

/// The median of `v`.
pub fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(|a, b| a.partial_cmp(b).unwrap());
    v[v.len() / 2]
}

/// `path` opened for appending rows, with the `header` line written first when the file is new
/// (its folder is created).
pub fn append_csv(path: &Path, header: &str) -> std::fs::File {
    use std::io::Write;
    std::fs::create_dir_all(path.parent().expect("a file in a folder")).expect("CSV folder");
    let new = !path.exists();
    let mut csv = std::fs::OpenOptions::new()
        .create(true)
        .append(true)
        .open(path)
        .expect("CSV file");
    if new {
        writeln!(csv, "{header}").expect("CSV header");
    }
    csv
}
