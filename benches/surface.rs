//! Surface benchmark: `rankine mesh` (isotropic and anisotropic) against splashsurf on the same
//! particle files, alternating runs in one command.
//!
//!   cargo bench --bench surface [-- --rounds N --threads T --no-1m]
//!
//! Inputs (generated under target/bench/surface/ on first use): a jittered 300k-particle block
//! 1.0 x 0.6 x 0.5 m at spacing 0.01 m, a 1M-particle block 1.25 x 1.0 x 0.8 m, and frame 15
//! (t = 0.6 s) of the reference dam break. Parameters as the issue sets them for splashsurf:
//! `-r spacing/2 -l 2.0 -c 0.5 -t 0.6 -n T`; rankine isotropic uses the same iso 0.6, anisotropic
//! its calibrated default. Each rankine kernel runs twice: with its default vertex attributes
//! (velocity, speed, vorticity), and with `--no-attributes` ("positions only"), the output
//! splashsurf writes with these flags. The table gives each tool's median wall time over the
//! peer's on the same input. Both tools run as child processes; wall time, CPU time and peak RSS
//! come from wait4. splashsurf is `pysplashsurf` from PyPI (installed into target/peers/venv).

#[path = "common/child.rs"]
mod child;

use child::{median, run, Measure, Setup};
use rankine::io::ply::{write_particles, ParticleVertex};
use std::path::{Path, PathBuf};
use std::process::Command;

/// A tool of the comparison: its label and how to run it once.
type Tool<'a> = (&'a str, Box<dyn Fn() -> Measure>);

fn faces(ply: &Path) -> u64 {
    let bytes = std::fs::read(ply).expect("mesh written");
    let head = String::from_utf8_lossy(&bytes[..bytes.len().min(4096)]).into_owned();
    head.lines()
        .find_map(|l| l.strip_prefix("element face "))
        .and_then(|n| n.trim().parse().ok())
        .unwrap_or(0)
}

fn block(path: &Path, lo: [f32; 3], hi: [f32; 3], h: f32) {
    if path.exists() {
        return;
    }
    let mut s = 42u64;
    let mut rnd = move || {
        s ^= s << 13;
        s ^= s >> 7;
        s ^= s << 17;
        ((s >> 11) as f64 / (1u64 << 52) as f64 - 1.0) as f32
    };
    let n = [0, 1, 2].map(|k| ((hi[k] - lo[k]) / h).round() as i32);
    let mut pts = Vec::new();
    for k in 0..n[2] {
        for j in 0..n[1] {
            for i in 0..n[0] {
                let p = [
                    lo[0] + (i as f32 + 0.5) * h,
                    lo[1] + (j as f32 + 0.5) * h,
                    lo[2] + (k as f32 + 0.5) * h,
                ];
                let mut v = [0.0f32; 11];
                for c in 0..3 {
                    v[c] = p[c] + 0.05 * h * rnd();
                }
                pts.push(ParticleVertex(v, rankine::io::ply::NO_ID));
            }
        }
    }
    let mut f = std::io::BufWriter::new(std::fs::File::create(path).unwrap());
    write_particles(&mut f, &[], &pts, false).unwrap();
}

fn main() {
    let s = Setup::new("surface");
    let (args, rounds, threads, root, dir, bin) =
        (s.args, s.rounds, s.threads, s.root, s.dir, s.bin);
    let splash = std::env::var_os("RANKINE_PEER_VENV")
        .map(PathBuf::from)
        .unwrap_or_else(|| root.join("target/peers/venv"))
        .join("bin/pysplashsurf");
    if !splash.exists() {
        let pip = splash.parent().unwrap().join("pip");
        let _ = Command::new("python3")
            .args(["-m", "venv"])
            .arg(splash.parent().unwrap().parent().unwrap())
            .status();
        let _ = Command::new(pip)
            .args(["install", "-q", "pysplashsurf"])
            .status();
    }
    let have_peer = splash.exists();

    block(
        &dir.join("block300k_0.ply"),
        [0.0; 3],
        [1.0, 0.6, 0.5],
        0.01,
    );
    let mut inputs = vec![("block 300k", "block300k_{}.ply")];
    if !args.iter().any(|a| a == "--no-1m") {
        block(&dir.join("block1m_0.ply"), [0.0; 3], [1.25, 1.0, 0.8], 0.01);
        inputs.push(("block 1M", "block1m_{}.ply"));
    }
    let dam = dir.join("dam_15.ply");
    if !dam.exists() {
        let cache = dir.join("dam_cache");
        let st = Command::new(&bin)
            .args([
                "simulate",
                root.join("scenes/dam_break.toml").to_str().unwrap(),
                "-o",
                cache.to_str().unwrap(),
                "--end-time",
                "0.6",
                "--quiet",
                "--resume",
            ])
            .status()
            .unwrap();
        assert!(st.success());
        std::fs::copy(cache.join("frames/frame_0015.ply"), &dam).unwrap();
    }
    inputs.push(("dam break frame (r 0.01)", "dam_{}.ply"));

    let mut csv = String::from("input,tool,threads,wall_s,cpu_s,peak_rss_mb,triangles\n");
    let mut table: Vec<(String, String, Vec<Measure>)> = Vec::new();
    for (name, pattern) in &inputs {
        let r = if pattern.starts_with("dam") {
            0.01
        } else {
            0.005
        };
        let file = dir.join(pattern.replace(
            "{}",
            if pattern.starts_with("dam") {
                "15"
            } else {
                "0"
            },
        ));
        let mut tools: Vec<Tool> = Vec::new();
        // The default mesh carries vertex attributes (velocity, speed, vorticity) that
        // splashsurf does not write; the "positions only" rows write what splashsurf writes.
        for (label, kernel, iso, attributes) in [
            ("rankine isotropic", "isotropic", Some("0.6"), true),
            ("rankine anisotropic", "anisotropic", None, true),
            (
                "rankine isotropic (positions only)",
                "isotropic",
                Some("0.6"),
                false,
            ),
            (
                "rankine anisotropic (positions only)",
                "anisotropic",
                None,
                false,
            ),
        ] {
            let (bin, pattern, dir, file) =
                (bin.clone(), dir.join(pattern), dir.clone(), file.clone());
            let out = dir.join(format!("out_{}", label.replace([' ', '(', ')'], "_")));
            tools.push((
                label,
                Box::new(move || {
                    let mut c = Command::new(&bin);
                    c.args([
                        "mesh",
                        pattern.to_str().unwrap(),
                        "-o",
                        out.to_str().unwrap(),
                        "--particle-radius",
                        &r.to_string(),
                        "--kernel",
                        kernel,
                        "--smoothing-length",
                        "2.0",
                        "--cube-size",
                        "0.5",
                        "--threads",
                        &threads.to_string(),
                        "--force",
                        "--quiet",
                    ]);
                    if let Some(iso) = iso {
                        c.args(["--iso", iso]);
                    }
                    if !attributes {
                        c.arg("--no-attributes");
                    }
                    let mut m = run(&mut c);
                    let stem = file
                        .file_stem()
                        .unwrap()
                        .to_string_lossy()
                        .rsplit('_')
                        .next()
                        .unwrap()
                        .parse::<u64>()
                        .unwrap();
                    m.count = faces(&out.join(format!("fluid_{stem:04}.ply")));
                    m
                }),
            ));
        }
        if have_peer {
            let (splash, file, out) =
                (splash.clone(), file.clone(), dir.join("splashsurf_out.ply"));
            tools.push((
                "splashsurf 0.14.1",
                Box::new(move || {
                    let mut c = Command::new(&splash);
                    c.args([
                        "reconstruct",
                        file.to_str().unwrap(),
                        "-r",
                        &r.to_string(),
                        "-l",
                        "2.0",
                        "-c",
                        "0.5",
                        "-t",
                        "0.6",
                        "-n",
                        &threads.to_string(),
                        "-o",
                        out.to_str().unwrap(),
                        "-q",
                    ]);
                    let mut m = run(&mut c);
                    m.count = faces(&out);
                    m
                }),
            ));
        }
        let mut per: Vec<Vec<Measure>> = tools.iter().map(|_| Vec::new()).collect();
        for round in 0..rounds {
            eprintln!("{name}: round {}/{rounds}", round + 1);
            for (k, (_, f)) in tools.iter().enumerate() {
                per[k].push(f());
            }
        }
        for ((label, _), ms) in tools.iter().zip(per) {
            for m in &ms {
                csv.push_str(&format!(
                    "{name},{label},{threads},{:.3},{:.3},{:.1},{}\n",
                    m.wall, m.cpu, m.rss_mb, m.count
                ));
            }
            table.push((name.to_string(), label.to_string(), ms));
        }
    }
    std::fs::write(root.join("target/bench/surface.csv"), csv).unwrap();
    let med = median;
    println!("\nsurface reconstruction, {threads} threads, median of {rounds} rounds (r = spacing/2, l 2, c 0.5)");
    println!(
        "{:<26} {:<37} {:>8} {:>8} {:>9} {:>11} {:>12}",
        "input", "tool", "wall s", "cpu s", "RSS MB", "triangles", "/ splashsurf"
    );
    for (name, label, ms) in &table {
        let wall = med(ms.iter().map(|m| m.wall).collect());
        // Ratio of medians against the peer on the same input, when it ran.
        let ratio = table
            .iter()
            .find(|(n, l, _)| n == name && l.starts_with("splashsurf"))
            .map(|(_, _, p)| format!("{:.2}", wall / med(p.iter().map(|m| m.wall).collect())))
            .unwrap_or_default();
        println!(
            "{:<26} {:<37} {:>8.2} {:>8.2} {:>9.0} {:>11} {:>12}",
            name,
            label,
            wall,
            med(ms.iter().map(|m| m.cpu).collect()),
            med(ms.iter().map(|m| m.rss_mb).collect()),
            ms[0].count,
            ratio
        );
    }
    println!("runs written to target/bench/surface.csv");
}
