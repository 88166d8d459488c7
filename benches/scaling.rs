//! Scaling benchmark: the reference dam break at three particle counts, on 1 and on T threads.
//!
//!   cargo bench --bench scaling [-- --rounds N --threads T --end-time S --resolutions 1,2.07,3.54
//!                                   --all-single --speedup-end-time S2]
//!
//! Each run is `rankine simulate scenes/dam_break.toml --resolution F --end-time S` as a child
//! process (the scene as shipped: IISPH with the Rankine refinement at beta 0.6). The default
//! resolutions divide the particle radius by 1, 2.07 and 3.54: 22,500, about 200,000 and about
//! 1,000,000 fluid particles. The default end time, 0.04 s (the first frame at the scene's 25 fps),
//! is the start of the collapse at every size: the same physical work, in more steps at the finer
//! sizes (the CFL step follows the radius: about 40, 80 and 140 steps).
//!
//! Reported per size (median of the rounds):
//! - ns per particle-step on T threads and on 1 thread, from the simulation's own stepping time
//!   (setup and frame output excluded), and their ratio, the thread speed-up. The largest size
//!   runs on T threads only (on 1 thread it alone would take about 6 minutes); `--all-single`
//!   runs it on 1 thread too;
//! - the neighbour stage's share of the stepping time (the `--log info` stage timers);
//! - peak RSS (wait4) and peak RSS per fluid particle.
//!
//! The last lines give the cost ratio of the largest size to the smallest, the memory per
//! particle between the two largest sizes (the difference in RSS over the difference in
//! particles, which removes the fixed part: binary, boundary, thread stacks), and the thread
//! speed-up at the smallest size over a longer window, `--speedup-end-time` (default 0.3 s, 300
//! steps; 0 skips it): in the 40 steps of 0.04 s at 22,500 particles the first neighbour builds,
//! which allocate and fault in the lists' pages, are a large part of the time and do not scale
//! (BENCHMARKS.md, 2026-12-23), so that window measures start-up more than the step. Every run
//! is written to target/bench/scaling.csv (its `end_time` column tells the two windows apart).

#[path = "common/child.rs"]
mod child;

use child::{flag, median, run, Measure, Setup};
use std::process::Command;

/// What one simulate run reported.
struct Sim {
    measure: Measure,
    fluid: u64,
    ns: f64,
    neighbor_share: f64,
}

/// The number right before `unit` in `text` (e.g. "1076 ns/particle-step").
fn number_before(text: &str, unit: &str) -> f64 {
    let at = text
        .find(unit)
        .unwrap_or_else(|| panic!("no '{unit}' in: {text}"));
    text[..at]
        .split_whitespace()
        .last()
        .and_then(|w| w.parse().ok())
        .unwrap_or_else(|| panic!("no number before '{unit}' in: {text}"))
}

/// The seconds a stage took, from the "stages: neighbours 4.61 s, turbulence ..." log line.
fn stage(text: &str, name: &str) -> f64 {
    let line = text
        .lines()
        .find(|l| l.contains("stages:"))
        .unwrap_or_else(|| panic!("no stage line in: {text}"));
    let at = line.find(name).expect("the stage is logged") + name.len();
    line[at..]
        .split_whitespace()
        .next()
        .and_then(|w| w.parse().ok())
        .expect("a stage time")
}

fn main() {
    let s = Setup::new("scaling");
    let end: f64 = flag(&s.args, "--end-time").map_or(0.04, |v| v.parse().expect("--end-time S"));
    let resolutions: Vec<f64> = flag(&s.args, "--resolutions").map_or(vec![1.0, 2.07, 3.54], |v| {
        v.split(',')
            .map(|f| f.parse().expect("--resolutions F,F,..."))
            .collect()
    });
    let speedup_end: f64 = flag(&s.args, "--speedup-end-time")
        .map_or(0.3, |v| v.parse().expect("--speedup-end-time S"));
    let scene = s.root.join("scenes/dam_break.toml");
    let out = s.dir.join("out");
    let simulate = |resolution: f64, threads: usize, end: f64| -> Sim {
        let mut c = Command::new(&s.bin);
        c.arg("simulate")
            .arg(&scene)
            .arg("-o")
            .arg(&out)
            .args(["--resolution", &resolution.to_string()])
            .args(["--end-time", &end.to_string()])
            .args(["--threads", &threads.to_string()])
            .args(["--force", "--quiet", "--log", "info"]);
        let measure = run(&mut c);
        let fluid = number_before(&measure.stdout, "fluid +") as u64;
        let ns = number_before(&measure.stdout, "ns/particle-step");
        let stages = [
            "neighbours",
            "turbulence",
            "advection",
            "pressure",
            "integration",
        ];
        let total: f64 = stages.iter().map(|n| stage(&measure.stderr, n)).sum();
        let neighbor_share = stage(&measure.stderr, "neighbours") / total;
        Sim {
            measure,
            fluid,
            ns,
            neighbor_share,
        }
    };

    let all_single = s.args.iter().any(|a| a == "--all-single");
    let thread_counts = if s.threads == 1 {
        vec![1]
    } else {
        vec![s.threads, 1]
    };
    let largest = resolutions.iter().cloned().fold(0.0, f64::max);
    let mut csv = String::from(
        "resolution,threads,round,fluid_particles,ns_per_particle_step,neighbor_share,wall_s,peak_rss_mb,end_time\n",
    );
    // runs[size][thread count] = the rounds
    let mut runs: Vec<Vec<Vec<Sim>>> = resolutions
        .iter()
        .map(|_| thread_counts.iter().map(|_| Vec::new()).collect())
        .collect();
    for round in 0..s.rounds {
        for (a, &resolution) in resolutions.iter().enumerate() {
            for (b, &threads) in thread_counts.iter().enumerate() {
                if b > 0 && resolution == largest && !all_single && resolutions.len() > 1 {
                    continue;
                }
                eprintln!(
                    "scaling bench: round {}/{}, resolution {resolution}, {threads} threads",
                    round + 1,
                    s.rounds
                );
                let r = simulate(resolution, threads, end);
                csv.push_str(&row(resolution, threads, round, &r, end));
                runs[a][b].push(r);
            }
        }
    }
    // The speed-up over the longer window: the smallest size, T threads then 1, each round.
    let smallest = resolutions.iter().cloned().fold(f64::INFINITY, f64::min);
    let mut long: Vec<(f64, f64)> = Vec::new();
    if speedup_end > 0.0 && thread_counts.len() > 1 {
        for round in 0..s.rounds {
            eprintln!(
                "scaling bench: round {}/{}, speed-up at resolution {smallest} over {speedup_end} s",
                round + 1,
                s.rounds
            );
            let many = simulate(smallest, s.threads, speedup_end);
            let one = simulate(smallest, 1, speedup_end);
            csv.push_str(&row(smallest, s.threads, round, &many, speedup_end));
            csv.push_str(&row(smallest, 1, round, &one, speedup_end));
            long.push((many.ns, one.ns));
        }
    }
    std::fs::write(s.root.join("target/bench/scaling.csv"), csv).unwrap();
    let _ = std::fs::remove_dir_all(&out);

    let ns = |a: usize, b: usize| median(runs[a][b].iter().map(|r| r.ns).collect());
    let share = |a: usize| median(runs[a][0].iter().map(|r| r.neighbor_share).collect());
    let rss = |a: usize| median(runs[a][0].iter().map(|r| r.measure.rss_mb).collect());
    let fluid = |a: usize| runs[a][0][0].fluid as f64;
    println!(
        "\nscaling, reference dam break (IISPH + Rankine beta 0.6), {end} s, median of {} rounds",
        s.rounds
    );
    let t = s.threads;
    println!(
        "| resolution | fluid particles | ns / particle-step, {t} threads | 1 thread | speed-up | neighbour share | peak RSS (MB) | RSS / particle (B) |"
    );
    println!("|---|---|---|---|---|---|---|---|");
    for (a, resolution) in resolutions.iter().enumerate() {
        let one = if !runs[a].get(1).is_none_or(|r| r.is_empty()) {
            format!("{:.0} | {:.2}", ns(a, 1), ns(a, 1) / ns(a, 0))
        } else {
            " | ".into()
        };
        println!(
            "| {resolution} | {:.0} | {:.0} | {one} | {:.0} % | {:.0} | {:.0} |",
            fluid(a),
            ns(a, 0),
            100.0 * share(a),
            rss(a),
            rss(a) * 1048576.0 / fluid(a)
        );
    }
    let (first, last) = (0, resolutions.len() - 1);
    if last > first {
        println!(
            "cost per particle-step, largest over smallest: {:.2}",
            ns(last, 0) / ns(first, 0)
        );
        let marginal = (rss(last) - rss(last - 1)) * 1048576.0 / (fluid(last) - fluid(last - 1));
        println!("memory per particle between the two largest sizes: {marginal:.0} B");
    }
    if !long.is_empty() {
        let speedups: Vec<f64> = long.iter().map(|(many, one)| one / many).collect();
        println!(
            "thread speed-up at resolution {smallest} over {speedup_end} s: {:.2} (rounds {}; {t} threads {:.0} ns, 1 thread {:.0} ns per particle-step)",
            median(speedups.clone()),
            speedups.iter().map(|x| format!("{x:.2}")).collect::<Vec<_>>().join(", "),
            median(long.iter().map(|l| l.0).collect()),
            median(long.iter().map(|l| l.1).collect()),
        );
    }
}

/// One line of scaling.csv.
fn row(resolution: f64, threads: usize, round: usize, r: &Sim, end: f64) -> String {
    format!(
        "{resolution},{threads},{round},{},{:.1},{:.4},{:.2},{:.1},{end}\n",
        r.fluid, r.ns, r.neighbor_share, r.measure.wall, r.measure.rss_mb
    )
}
