//! Reference-scene benchmark: every rankine model and solver against SPlisHSPlasH on the same dam
//! break, alternating runs in one command: rankine IISPH plain, plus the Rankine refinement
//! (its default Rankine sum, which gives back on every 3rd step, the sum giving back on every
//! step and every 2nd, `turbulence.interval`, and its potential induction,
//! `turbulence.induction = "potential"`, at its default every 3rd step and every step),
//! plus micropolar, plus vorticity confinement, plus particle shifting (`solver.shifting` 4),
//! plus shifting with the impact guard (`solver.max_compression` 0.02, issue 16's impact
//! settings), rankine DFSPH; SPlisHSPlasH IISPH and DFSPH.
//!
//!   cargo bench --bench sim_reference [-- --rounds N --end-time S --threads T --no-peer]
//!
//! Prints a table (median of the rounds), the models' costs over plain IISPH by wall time and
//! by the stage yardstick (each run's stage sum over its own pressure stage), and the
//! neighbour stage's share of each configuration's stage sum, and writes every run, with its
//! stage times, to `target/bench/sim_reference.csv`. Each round runs rankine's configurations and the peer's two
//! methods in an order rotated by one from the last round's, so that over several rounds no run
//! is always first or last on a host whose speed drifts; the models' costs and the ratios to the
//! peer are the medians of the per-round ratios, each ratio taken within one round. The peer runs from a Python virtual environment with
//! `pysplishsplash` (created under `target/peers/venv` on first use, or `RANKINE_PEER_VENV`).
//! Timing covers the stepping only (no setup, no output), wall clock, at the given thread count.

use rankine::scene::{Induction, SolverKind, TurbulenceModel};
use rankine::sim::World;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Instant;

#[derive(Clone, Debug)]
struct Run {
    tool: String,
    fluid: usize,
    boundary: usize,
    steps: u64,
    wall: f64,
    ns: f64,
    iterations: f64,
    avg_err: f64,
    max_err: f64,
    max_err_sampled: f64,
    turbulence_s: f64,
    /// rankine's per-stage wall times (s): neighbours, advection, pressure, integration
    /// (`World::stage_times`; zero for the peer).
    neighbors_s: f64,
    advection_s: f64,
    pressure_s: f64,
    integration_s: f64,
    /// Attempts the impact guard threw away and took again with half the step (0 without it).
    retaken: u64,
    /// The round the run belongs to (0-based).
    round: usize,
}

struct BenchOptions {
    rounds: usize,
    end_time: f64,
    threads: usize,
    peer: bool,
}

fn options() -> BenchOptions {
    let mut o = BenchOptions {
        rounds: 2,
        end_time: 1.0,
        threads: 2,
        peer: true,
    };
    let args: Vec<String> = std::env::args().skip(1).collect();
    let mut i = 0;
    while i < args.len() {
        let val = |i: usize| {
            args.get(i + 1)
                .unwrap_or_else(|| panic!("{} needs a value", args[i]))
                .clone()
        };
        match args[i].as_str() {
            "--rounds" => {
                o.rounds = val(i).parse().expect("--rounds N");
                i += 1;
            }
            "--end-time" => {
                o.end_time = val(i).parse().expect("--end-time S");
                i += 1;
            }
            "--threads" => {
                o.threads = val(i).parse().expect("--threads T");
                i += 1;
            }
            "--no-peer" => o.peer = false,
            _ => {} // cargo passes --bench and filters
        }
        i += 1;
    }
    o
}

/// One rankine configuration of a round.
struct Config {
    label: &'static str,
    solver: SolverKind,
    model: TurbulenceModel,
    /// How the Rankine refinement induces its velocity (`turbulence.induction`).
    induction: Induction,
    /// Steps between refinements (`turbulence.interval`; `None`: the default, every 3rd step for
    /// the Rankine refinement, either induction).
    interval: Option<u32>,
    /// Particle shifting coefficient `solver.shifting` (0 = off).
    shifting: f64,
    /// Impact guard `solver.max_compression` (fraction of rho0; 0 = off).
    max_compression: f64,
}

/// The rankine runs of a round, in order.
const OURS: [Config; 11] = [
    Config {
        label: "rankine IISPH",
        solver: SolverKind::Iisph,
        model: TurbulenceModel::None,
        induction: Induction::Sum,
        interval: None,
        shifting: 0.0,
        max_compression: 0.0,
    },
    Config {
        label: "rankine IISPH + Rankine",
        solver: SolverKind::Iisph,
        model: TurbulenceModel::Rankine,
        induction: Induction::Sum,
        interval: None,
        shifting: 0.0,
        max_compression: 0.0,
    },
    Config {
        label: "rankine IISPH + Rankine, every step",
        solver: SolverKind::Iisph,
        model: TurbulenceModel::Rankine,
        induction: Induction::Sum,
        interval: Some(1),
        shifting: 0.0,
        max_compression: 0.0,
    },
    Config {
        label: "rankine IISPH + Rankine, every 2nd step",
        solver: SolverKind::Iisph,
        model: TurbulenceModel::Rankine,
        induction: Induction::Sum,
        interval: Some(2),
        shifting: 0.0,
        max_compression: 0.0,
    },
    Config {
        label: "rankine IISPH + Rankine potential",
        solver: SolverKind::Iisph,
        model: TurbulenceModel::Rankine,
        induction: Induction::Potential,
        interval: None,
        shifting: 0.0,
        max_compression: 0.0,
    },
    Config {
        label: "rankine IISPH + Rankine potential, every step",
        solver: SolverKind::Iisph,
        model: TurbulenceModel::Rankine,
        induction: Induction::Potential,
        interval: Some(1),
        shifting: 0.0,
        max_compression: 0.0,
    },
    Config {
        label: "rankine IISPH + micropolar",
        solver: SolverKind::Iisph,
        model: TurbulenceModel::Micropolar,
        induction: Induction::Sum,
        interval: None,
        shifting: 0.0,
        max_compression: 0.0,
    },
    Config {
        label: "rankine IISPH + confinement",
        solver: SolverKind::Iisph,
        model: TurbulenceModel::VorticityConfinement,
        induction: Induction::Sum,
        interval: None,
        shifting: 0.0,
        max_compression: 0.0,
    },
    Config {
        label: "rankine IISPH + shifting",
        solver: SolverKind::Iisph,
        model: TurbulenceModel::None,
        induction: Induction::Sum,
        interval: None,
        shifting: 4.0,
        max_compression: 0.0,
    },
    Config {
        label: "rankine IISPH + shifting + guard",
        solver: SolverKind::Iisph,
        model: TurbulenceModel::None,
        induction: Induction::Sum,
        interval: None,
        shifting: 4.0,
        max_compression: 0.02,
    },
    Config {
        label: "rankine DFSPH",
        solver: SolverKind::Dfsph,
        model: TurbulenceModel::None,
        induction: Induction::Sum,
        interval: None,
        shifting: 0.0,
        max_compression: 0.0,
    },
];

fn ours(c: &Config, end_time: f64) -> Run {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/dam_break.toml");
    let mut scene = rankine::scene::load(&path).expect("reference scene");
    scene.output.end_time = end_time;
    scene.solver.dt = Some(0.001);
    scene.solver.max_avg_density_error = 0.001;
    scene.turbulence.model = c.model;
    scene.turbulence.induction = c.induction;
    scene.turbulence.interval = c.interval;
    scene.solver.kind = c.solver;
    scene.solver.shifting = c.shifting;
    scene.solver.max_compression = c.max_compression;
    let mut world = World::new(&scene).expect("world");
    let (mut steps, mut its, mut avg_sum, mut max_err, mut max_sampled, mut retaken) =
        (0u64, 0u64, 0.0, 0.0f64, 0.0f64, 0u64);
    let t0 = Instant::now();
    while world.time() < end_time - 1e-9 {
        let rep = world
            .step(end_time - world.time())
            .expect("reference scene is stable");
        steps += 1;
        retaken += u64::from(rep.retakes);
        its += rep.solve.iterations as u64;
        avg_sum += rep.avg_density_error;
        max_err = max_err.max(rep.max_density_error);
        if steps % 50 == 0 {
            max_sampled = max_sampled.max(rep.max_density_error);
        }
    }
    let wall = t0.elapsed().as_secs_f64();
    let n = world.particle_count();
    let times = world.stage_times();
    Run {
        tool: c.label.to_string(),
        fluid: n,
        boundary: world.boundary.len(),
        steps,
        wall,
        ns: wall * 1e9 / (steps as f64 * n as f64),
        iterations: its as f64 / steps as f64,
        avg_err: avg_sum / steps as f64,
        max_err,
        max_err_sampled: max_sampled,
        turbulence_s: times.turbulence.as_secs_f64(),
        neighbors_s: times.neighbors.as_secs_f64(),
        advection_s: times.advection.as_secs_f64(),
        pressure_s: times.pressure.as_secs_f64(),
        integration_s: times.integration.as_secs_f64(),
        retaken,
        round: 0,
    }
}

fn peer_venv() -> Option<PathBuf> {
    let venv = std::env::var_os("RANKINE_PEER_VENV")
        .map(PathBuf::from)
        .unwrap_or_else(|| Path::new(env!("CARGO_MANIFEST_DIR")).join("target/peers/venv"));
    let python = venv.join("bin/python");
    // A venv made for another peer (the surface bench's pysplashsurf) may lack pysplishsplash.
    let has_peer = || {
        Command::new(&python)
            .args(["-c", "import pysplishsplash"])
            .env("LD_PRELOAD", rankine::study::peer::gl_dispatch())
            .output()
            .is_ok_and(|o| o.status.success())
    };
    if !python.exists() || !has_peer() {
        eprintln!(
            "installing pysplishsplash (PyPI) into {} ...",
            venv.display()
        );
        let ok = (python.exists()
            || Command::new("python3")
                .args(["-m", "venv"])
                .arg(&venv)
                .status()
                .is_ok_and(|s| s.success()))
            && Command::new(venv.join("bin/pip"))
                .args(["install", "-q", "pysplishsplash", "numpy"])
                .status()
                .is_ok_and(|s| s.success());
        if !ok {
            eprintln!("peer unavailable: could not install pysplishsplash");
            return None;
        }
    }
    Some(python)
}

fn peer(python: &Path, method: &str, end_time: f64, threads: usize) -> Option<Run> {
    let script =
        Path::new(env!("CARGO_MANIFEST_DIR")).join("benches/peers/splishsplash_reference.py");
    let out = Path::new(env!("CARGO_MANIFEST_DIR")).join("target/peers/run");
    let gl = rankine::study::peer::gl_dispatch();
    let o = Command::new(python)
        .arg(&script)
        .arg(&out)
        .args(["--end-time", &end_time.to_string(), "--method", method])
        .env("OMP_NUM_THREADS", threads.to_string())
        .env("LD_PRELOAD", gl)
        .output()
        .ok()?;
    let text = String::from_utf8_lossy(&o.stdout);
    let line = text.lines().find_map(|l| l.strip_prefix("RESULT "))?;
    let v: serde_json::Value = serde_json::from_str(line).expect("the peer prints JSON");
    let num = |key: &str| -> f64 {
        v[key]
            .as_f64()
            .unwrap_or_else(|| panic!("peer result lacks {key}"))
    };
    Some(Run {
        tool: format!("SPlisHSPlasH {}", method.to_uppercase()),
        fluid: num("fluid_particles") as usize,
        boundary: num("boundary_particles") as usize,
        steps: num("steps") as u64,
        wall: num("wall_s"),
        ns: num("ns_per_particle_step"),
        iterations: num("iterations"),
        avg_err: num("avg_density_error_sampled"),
        max_err: f64::NAN,
        max_err_sampled: num("max_density_error_sampled"),
        turbulence_s: 0.0,
        neighbors_s: 0.0,
        advection_s: 0.0,
        pressure_s: 0.0,
        integration_s: 0.0,
        retaken: 0,
        round: 0,
    })
}

impl Run {
    /// The sum of rankine's stage times (s).
    fn stage_sum(&self) -> f64 {
        self.neighbors_s
            + self.turbulence_s
            + self.advection_s
            + self.pressure_s
            + self.integration_s
    }
}

/// The median; of an even count, the mean of the two middle values.
fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(|a, b| a.partial_cmp(b).unwrap());
    let n = v.len();
    if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    }
}

fn main() {
    let o = options();
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(o.threads)
        .build()
        .expect("thread pool");
    let python = if o.peer { peer_venv() } else { None };
    let mut runs: Vec<Run> = Vec::new();
    for round in 0..o.rounds {
        eprintln!("round {}/{}", round + 1, o.rounds);
        // Rankine's configurations, then the peer's two methods (when the peer is there), in an
        // order rotated by `round`.
        let jobs = OURS.len() + if python.is_some() { 2 } else { 0 };
        for k in 0..jobs {
            let job = (k + round) % jobs;
            if let Some(c) = OURS.get(job) {
                let run = pool.install(|| ours(c, o.end_time));
                runs.push(Run { round, ..run });
            } else if let Some(p) = &python {
                let method = ["iisph", "dfsph"][job - OURS.len()];
                match peer(p, method, o.end_time, o.threads) {
                    Some(r) => runs.push(Run { round, ..r }),
                    None => eprintln!("peer {method} run failed"),
                }
            }
        }
    }
    let csv = Path::new(env!("CARGO_MANIFEST_DIR")).join("target/bench/sim_reference.csv");
    std::fs::create_dir_all(csv.parent().unwrap()).unwrap();
    let mut text = String::from("tool,threads,fluid_particles,boundary_particles,steps,wall_s,ns_per_particle_step,iterations,avg_density_error,max_density_error,max_density_error_every_50_steps,turbulence_s,round,retaken_attempts,neighbors_s,advection_s,pressure_s,integration_s\n");
    for r in &runs {
        text.push_str(&format!(
            "\"{}\",{},{},{},{},{:.3},{:.1},{:.3},{:.6},{:.6},{:.6},{:.3},{},{},{:.3},{:.3},{:.3},{:.3}\n",
            // Quoted (RFC 4180): the configurations' names hold commas ("..., every step").
            r.tool.replace('"', "\"\""),
            o.threads,
            r.fluid,
            r.boundary,
            r.steps,
            r.wall,
            r.ns,
            r.iterations,
            r.avg_err,
            r.max_err,
            r.max_err_sampled,
            r.turbulence_s,
            r.round,
            r.retaken,
            r.neighbors_s,
            r.advection_s,
            r.pressure_s,
            r.integration_s
        ));
    }
    std::fs::write(&csv, text).unwrap();

    println!(
        "\nreference dam break, {} s simulated, fixed dt 1 ms, 0.1 % tolerance, {} threads, median of {} rounds",
        o.end_time, o.threads, o.rounds
    );
    println!(
        "{:<46} {:>8} {:>8} {:>6} {:>9} {:>10} {:>7} {:>9} {:>9} {:>9} {:>8}",
        "tool",
        "fluid",
        "boundary",
        "steps",
        "wall s",
        "ns/p-step",
        "iters",
        "avg err",
        "max err",
        "max@50",
        "retakes"
    );
    let tools: Vec<String> = runs.iter().fold(Vec::new(), |mut v, r| {
        if !v.contains(&r.tool) {
            v.push(r.tool.clone());
        }
        v
    });
    let mut med = std::collections::HashMap::new();
    for t in &tools {
        let rs: Vec<&Run> = runs.iter().filter(|r| &r.tool == t).collect();
        let ns = median(rs.iter().map(|r| r.ns).collect());
        med.insert(t.clone(), ns);
        let r = rs[0];
        println!(
            "{:<46} {:>8} {:>8} {:>6} {:>9.2} {:>10.0} {:>7.2} {:>8.3}% {:>8.2}% {:>8.2}% {:>8}",
            t,
            r.fluid,
            r.boundary,
            r.steps,
            median(rs.iter().map(|r| r.wall).collect()),
            ns,
            median(rs.iter().map(|r| r.iterations).collect()),
            100.0 * median(rs.iter().map(|r| r.avg_err).collect()),
            100.0 * rs.iter().map(|r| r.max_err).fold(f64::NAN, f64::max),
            100.0 * rs.iter().map(|r| r.max_err_sampled).fold(0.0, f64::max),
            r.retaken
        );
    }
    // `metric(a)` over `metric(b)` in every round that has both, and their median.
    let per_round_of = |a: &str, b: &str, metric: &dyn Fn(&Run) -> Option<f64>| {
        let value = |tool: &str, round: usize| {
            runs.iter()
                .find(|r| r.tool == tool && r.round == round)
                .and_then(metric)
        };
        let ratios: Vec<f64> = (0..o.rounds)
            .filter_map(|k| Some(value(a, k)? / value(b, k)?))
            .collect();
        let m = if ratios.is_empty() {
            f64::NAN
        } else {
            median(ratios.clone())
        };
        (m, ratios)
    };
    // Cost per particle-step by wall time.
    let per_round = |a: &str, b: &str| per_round_of(a, b, &|r: &Run| Some(r.ns));
    // The stage yardstick: each run's stage sum over its own pressure stage. Under IISPH the
    // pressure stage does the same work in every configuration (the same scene and fixed dt,
    // iterations within a few per cent, printed above), so a host that slows during a run slows
    // both, and the ratio of two runs is steadier than their wall times. It does not see what
    // changes the pressure work itself: a retaken step repeats every stage, so the guard's
    // retakes count only in the wall-time figure.
    let yardstick = |r: &Run| (r.pressure_s > 0.0).then(|| r.stage_sum() / r.pressure_s);
    let list = |v: &[f64], f: &dyn Fn(f64) -> String| {
        v.iter().map(|&x| f(x)).collect::<Vec<_>>().join(", ")
    };
    let percent = |x: f64| format!("{:+.1} %", 100.0 * (x - 1.0));
    for c in OURS.iter().skip(1) {
        if c.solver == SolverKind::Iisph {
            let label = c.label;
            let (m, rounds) = per_round(label, "rankine IISPH");
            println!(
                "{label}: {} per step over plain IISPH (median of the rounds' ratios; rounds {})",
                percent(m),
                list(&rounds, &percent)
            );
            let (m, rounds) = per_round_of(label, "rankine IISPH", &yardstick);
            println!(
                "{label}: {} over plain IISPH by the stage yardstick (stage sum over pressure stage; rounds {})",
                percent(m),
                list(&rounds, &percent)
            );
        }
    }
    for c in OURS.iter() {
        let shares: Vec<f64> = runs
            .iter()
            .filter(|r| r.tool == c.label && r.stage_sum() > 0.0)
            .map(|r| r.neighbors_s / r.stage_sum())
            .collect();
        if !shares.is_empty() {
            println!(
                "{}: neighbour stage {:.1} % of the stage sum (median; rounds {})",
                c.label,
                100.0 * median(shares.clone()),
                list(&shares, &|x| format!("{:.1} %", 100.0 * x))
            );
        }
    }
    if med.contains_key("SPlisHSPlasH DFSPH") {
        let (m, rounds) = per_round("rankine DFSPH", "SPlisHSPlasH DFSPH");
        println!(
            "rankine DFSPH over SPlisHSPlasH DFSPH per particle-step: {m:.3} (median of the rounds' ratios; rounds {})",
            list(&rounds, &|x| format!("{x:.3}"))
        );
    }
    if med.contains_key("SPlisHSPlasH IISPH") {
        let (m, rounds) = per_round("rankine IISPH", "SPlisHSPlasH IISPH");
        let (m_refined, _) = per_round("rankine IISPH + Rankine", "SPlisHSPlasH IISPH");
        println!(
            "rankine IISPH over SPlisHSPlasH IISPH per particle-step: {m:.3} (median of the rounds' ratios; rounds {}); speed-up {:.2}x (plain), {:.2}x (with refinement)",
            list(&rounds, &|x| format!("{x:.3}")),
            1.0 / m,
            1.0 / m_refined
        );
    }
    println!("runs written to {}", csv.display());
}
