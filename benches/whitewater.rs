//! Whitewater benchmark: `rankine whitewater` against `rankine mesh` of the same frames, on the
//! reference dam break, alternating runs in one command.
//!
//!   cargo bench --bench whitewater [-- --rounds N --threads T]
//!
//! Input (simulated under target/bench/whitewater/ on first use): the reference dam break
//! (`scenes/dam_break.toml`, 22,500 fluid particles) to 1 s, frames 0..25 at 25 fps. Each round
//! runs, as child processes (wall time here, CPU time and peak RSS from wait4):
//! - `rankine whitewater` at the paper's defaults (a few hundred diffuse particles);
//! - `rankine whitewater` with the thresholds lowered to the shot's speeds, `kinetic_energy =
//!   [0.5, 5.0]` J/kg and `trapped_air = [1.0, 5.0]` m/s (about 1.7 10^5 diffuse particles);
//! - `rankine mesh` (anisotropic, the defaults) of the same 26 frames.
//!
//! The table gives the cost per frame, its ratio to meshing (the goal: at most 1), the peak
//! diffuse count from `stats.csv`, and the memory per diffuse particle: the difference in peak
//! RSS between the two whitewater runs over the difference in their peak diffuse counts.
//! Every run is written to target/bench/whitewater.csv.

#[path = "common/child.rs"]
mod child;

use child::{median, run, Measure, Setup};
use std::path::{Path, PathBuf};
use std::process::Command;

/// Frames 0..=LAST of the cache are processed by every run.
const LAST: u64 = 25;

/// The largest number of diffuse particles of any frame in a whitewater run's stats.csv.
fn peak_diffuse(out: &Path) -> u64 {
    let text = std::fs::read_to_string(out.join("whitewater/stats.csv")).expect("stats.csv");
    text.lines()
        .skip(1)
        .map(|l| {
            l.split(',')
                .skip(2)
                .take(3)
                .map(|c| c.parse::<u64>().expect("a count"))
                .sum::<u64>()
        })
        .max()
        .unwrap_or(0)
}

fn main() {
    let s = Setup::new("whitewater");
    let (rounds, threads, root, dir, bin) = (s.rounds, s.threads, s.root, s.dir, s.bin);
    let cache = dir.join("cache");
    let st = Command::new(&bin)
        .args([
            "simulate",
            root.join("scenes/dam_break.toml").to_str().unwrap(),
        ])
        .args(["-o", cache.to_str().unwrap(), "--end-time", "1.0"])
        .args(["--quiet", "--resume"])
        .status()
        .unwrap();
    assert!(st.success(), "simulating the reference dam break failed");
    let config = dir.join("dense.toml");
    std::fs::write(
        &config,
        "[whitewater]\nkinetic_energy = [0.5, 5.0]\ntrapped_air = [1.0, 5.0]\n",
    )
    .unwrap();
    let frames = format!("0..{LAST}");
    let threads_s = threads.to_string();

    // `rankine STAGE CACHE -o OUT EXTRA` over the frames, forced, on the benchmark's threads.
    let stage = |name: &str, out: &Path, extra: &[&str]| {
        let mut c = Command::new(&bin);
        c.args([name, cache.to_str().unwrap(), "-o", out.to_str().unwrap()]);
        c.args(extra);
        c.args([
            "--frames",
            &frames,
            "--threads",
            &threads_s,
            "--force",
            "--quiet",
        ]);
        c
    };
    let (plain, dense) = (dir.join("ww_default"), dir.join("ww_dense"));
    let whitewater = |out: &Path, extra: &[&str]| stage("whitewater", out, extra);
    let mesh = stage("mesh", &dir.join("meshes"), &[]);
    // (label, command, output folder whose stats.csv holds the diffuse counts)
    let mut runs: Vec<(&str, Command, Option<PathBuf>)> = vec![
        (
            "whitewater, paper defaults",
            whitewater(&plain, &[]),
            Some(plain.clone()),
        ),
        (
            "whitewater, lowered thresholds",
            whitewater(&dense, &["--config", config.to_str().unwrap()]),
            Some(dense.clone()),
        ),
        ("mesh, anisotropic defaults", mesh, None),
    ];
    let mut per: Vec<Vec<Measure>> = runs.iter().map(|_| Vec::new()).collect();
    let mut csv = String::from("run,round,threads,frames,wall_s,cpu_s,peak_rss_mb,peak_diffuse\n");
    for round in 0..rounds {
        eprintln!("whitewater bench: round {}/{rounds}", round + 1);
        for (k, (label, cmd, out)) in runs.iter_mut().enumerate() {
            let mut m = run(cmd);
            m.count = out.as_deref().map(peak_diffuse).unwrap_or(0);
            csv.push_str(&format!(
                "\"{}\",{round},{threads},{},{:.3},{:.3},{:.1},{}\n",
                // Quoted (RFC 4180): the runs' labels hold commas ("mesh, anisotropic defaults").
                label.replace('"', "\"\""),
                LAST + 1,
                m.wall,
                m.cpu,
                m.rss_mb,
                m.count
            ));
            per[k].push(m);
        }
    }
    std::fs::write(root.join("target/bench/whitewater.csv"), csv).unwrap();

    let n = (LAST + 1) as f64;
    let wall = |k: usize| median(per[k].iter().map(|m| m.wall).collect());
    let rss = |k: usize| median(per[k].iter().map(|m| m.rss_mb).collect());
    let mesh_per_frame = wall(2) / n;
    println!(
        "\nwhitewater against meshing, reference dam break (22,500 fluid particles), frames 0..{LAST}, {threads} threads, median of {rounds} rounds"
    );
    println!(
        "{:<28} {:>14} {:>10} {:>12} {:>10} {:>8}",
        "run", "peak diffuse", "wall s", "s per frame", "vs mesh", "RSS MB"
    );
    for (k, (label, _, out)) in runs.iter().enumerate() {
        let diffuse = if out.is_some() {
            per[k][0].count.to_string()
        } else {
            String::new()
        };
        println!(
            "{:<28} {:>14} {:>10.2} {:>12.3} {:>10.2} {:>8.1}",
            label,
            diffuse,
            wall(k),
            wall(k) / n,
            wall(k) / n / mesh_per_frame,
            rss(k)
        );
    }
    let extra = per[1][0].count as f64 - per[0][0].count as f64;
    if extra > 0.0 {
        println!(
            "memory per diffuse particle: {:.0} bytes (peak RSS difference of the two whitewater runs over their peak diffuse counts)",
            (rss(1) - rss(0)) * 1024.0 * 1024.0 / extra
        );
    }
    println!("runs written to target/bench/whitewater.csv");
}
