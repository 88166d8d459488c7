//! SPlisHSPlasH points for the speed-accuracy chart: the study's base scene run in the peer
//! (PyPI `pysplishsplash`), on the same machine in the same study run, by the script
//! `pipelines/studies/peers/splishsplash_study.py` (compiled in and written next to its
//! results, so a study works from any folder).
//!
//! Only scenes the peer can be given exactly are translated: one box of fluid in a container,
//! artificial viscosity, no other solids. Anything else is refused with a note, and the chart
//! shows rankine's points only. The peer always runs plain SPH (no turbulence model), at the
//! study's `[peer]` methods and tolerances.

use crate::scene::{Boundary, FluidBlock, Scene, ViscosityModel};
use crate::study::metrics;
use crate::study::Study;
use std::path::{Path, PathBuf};
use std::process::Command;

const SCRIPT: &str = include_str!("../../pipelines/studies/peers/splishsplash_study.py");

/// One peer run.
#[derive(Clone, Debug)]
pub struct PeerResult {
    /// Row name in `study.csv`.
    pub name: String,
    /// Tool and method, e.g. "SPlisHSPlasH DFSPH".
    pub tool: String,
    /// `iisph` or `dfsph`.
    pub method: String,
    /// Tolerance (fraction of rho0).
    pub tolerance: f64,
    /// Particle radius (m).
    pub particle_radius: f64,
    /// Fluid particles.
    pub particles: u64,
    /// Steps.
    pub steps: u64,
    /// Simulated time (s).
    pub simulated: f64,
    /// Wall time of the stepping (s).
    pub wall: f64,
    /// ns per fluid-particle step.
    pub ns_per_particle_step: f64,
    /// Mean solver iterations per step.
    pub iterations: f64,
    /// Largest compression at the output frames (fraction).
    pub max_density_error: f64,
    /// Mean front error against Martin & Moyce (fraction).
    pub front_error: Option<f64>,
}

/// The Python interpreter to use.
fn python(study: &Study) -> PathBuf {
    study
        .peer
        .as_ref()
        .and_then(|p| p.python.clone())
        .or_else(|| std::env::var_os("RANKINE_PEER_PYTHON").map(PathBuf::from))
        .unwrap_or_else(|| PathBuf::from("target/peers/venv/bin/python"))
}

/// The system's libGLdispatch (empty when absent), which the pysplishsplash wheel needs
/// preloaded (`LD_PRELOAD`).
pub fn gl_dispatch() -> String {
    Command::new("sh")
        .args([
            "-c",
            "ldconfig -p 2>/dev/null | awk '/libGLdispatch.so.0 /{print $NF; exit}'",
        ])
        .output()
        .map(|o| String::from_utf8_lossy(&o.stdout).trim().to_string())
        .unwrap_or_default()
}

/// The peer's description of `scene`, or why it cannot be given one.
fn spec(scene: &Scene, study: &Study, method: &str, tolerance: f64) -> Result<String, String> {
    let [FluidBlock::Box(fluid)] = scene.fluid.as_slice() else {
        return Err("the peer comparison needs exactly one box of fluid".into());
    };
    let [Boundary::Container(c)] = scene.boundary.as_slice() else {
        return Err("the peer comparison needs exactly one solid, a container".into());
    };
    let (min, max) = (c.min, c.max);
    if scene.viscosity.model != ViscosityModel::Artificial {
        return Err("the peer comparison needs viscosity.model = \"artificial\"".into());
    }
    let front = study.front.as_ref();
    Ok(format!(
        "{{\"particle_radius\": {}, \"rest_density\": {}, \"viscosity\": {}, \"fluid_min\": {:?}, \"fluid_max\": {:?}, \"container_min\": {:?}, \"container_max\": {:?}, \"end_time\": {}, \"fps\": {}, \"method\": \"{method}\", \"tolerance\": {tolerance}, \"cfl_factor\": {}, \"dt_min\": {}, \"dt_max\": {}, \"front_axis\": {}, \"front_origin\": {}}}",
        scene.particle_radius,
        scene.rest_density,
        scene.viscosity.coefficient,
        fluid.min,
        fluid.max,
        min,
        max,
        scene.output.end_time,
        scene.output.fps,
        scene.solver.cfl_factor,
        scene.solver.dt_min.max(1e-4),
        scene.dt_max(),
        front.map(|f| f.axis).unwrap_or(0),
        front.map(|f| f.origin).unwrap_or(0.0),
    ))
}

/// Runs every method x tolerance of the study's `[peer]` on the geometry, resolution, viscosity
/// and time stepping of `scene` (the first variant's). Like a variant, a finished peer run is
/// kept (`OUT/peer/NAME/result.json`) and reused unless `force`, so redrawing the charts does not
/// re-time the peer on a different run than the variants. Err carries the note for the report.
pub fn run_all(
    study: &Study,
    scene: &Scene,
    out: &Path,
    force: bool,
) -> Result<Vec<PeerResult>, String> {
    let Some(peer) = &study.peer else {
        return Ok(Vec::new());
    };
    let py = python(study);
    let gl = gl_dispatch();
    let probe = Command::new(&py)
        .args(["-c", "import pysplishsplash"])
        .env("LD_PRELOAD", &gl)
        .output();
    if !probe.is_ok_and(|o| o.status.success()) {
        return Err(format!(
            "SPlisHSPlasH points left out: {} cannot import pysplishsplash (create it with `python3 -m venv target/peers/venv && target/peers/venv/bin/pip install pysplishsplash numpy`, or set [peer] python or RANKINE_PEER_PYTHON)",
            py.display()
        ));
    }
    let dir = out.join("peer");
    std::fs::create_dir_all(&dir).map_err(|e| format!("{}: {e}", dir.display()))?;
    let script = dir.join("splishsplash_study.py");
    std::fs::write(&script, SCRIPT).map_err(|e| format!("{}: {e}", script.display()))?;
    let g = glam::DVec3::from_array(scene.gravity).length();
    let mut results = Vec::new();
    for method in &peer.methods {
        for &tolerance in &peer.tolerances {
            let name = format!("splishsplash_{method}_{tolerance}");
            let run_dir = dir.join(&name);
            std::fs::create_dir_all(&run_dir).map_err(|e| format!("{}: {e}", run_dir.display()))?;
            let spec_path = run_dir.join("spec.json");
            let spec_text = spec(scene, study, method, tolerance)?;
            let result_path = run_dir.join("result.json");
            let kept = match (force, std::fs::read_to_string(&spec_path)) {
                (false, Ok(old)) if old == spec_text => std::fs::read_to_string(&result_path).ok(),
                _ => None,
            };
            let line = match kept {
                Some(line) => line,
                None => {
                    let _ = std::fs::remove_file(&result_path);
                    std::fs::write(&spec_path, &spec_text)
                        .map_err(|e| format!("{}: {e}", spec_path.display()))?;
                    let threads = rayon::current_num_threads().to_string();
                    let o = Command::new(&py)
                        .arg(&script)
                        .arg(&spec_path)
                        .arg(&run_dir)
                        .env("OMP_NUM_THREADS", &threads)
                        .env("LD_PRELOAD", &gl)
                        .output()
                        .map_err(|e| format!("running {}: {e}", py.display()))?;
                    let text = String::from_utf8_lossy(&o.stdout);
                    let Some(line) = text.lines().find_map(|l| l.strip_prefix("RESULT ")) else {
                        return Err(format!(
                            "SPlisHSPlasH {method} at {tolerance} failed: {}",
                            String::from_utf8_lossy(&o.stderr)
                                .lines()
                                .last()
                                .unwrap_or("no output")
                        ));
                    };
                    crate::cache::atomic::write_bytes(&result_path, line.as_bytes())
                        .map_err(|e| format!("{}: {e}", result_path.display()))?;
                    line.to_string()
                }
            };
            let v: serde_json::Value = serde_json::from_str(&line)
                .map_err(|e| format!("SPlisHSPlasH {method} result: {e}"))?;
            let number = |key: &str| v[key].as_f64().unwrap_or(f64::NAN);
            let front: Vec<(f64, f64)> = v["front"]
                .as_array()
                .map(|a| {
                    a.iter()
                        .filter_map(|p| Some((p[0].as_f64()?, p[1].as_f64()?)))
                        .collect()
                })
                .unwrap_or_default();
            let front_error = study.front.as_ref().and_then(|f| {
                let z: Vec<(f64, f64)> = front.iter().map(|&(t, x)| (t, x / f.width)).collect();
                metrics::front_error(&z, f.width, g).map(|e| e.0)
            });
            results.push(PeerResult {
                name,
                tool: v["tool"].as_str().unwrap_or("SPlisHSPlasH").to_string(),
                method: method.clone(),
                tolerance,
                particle_radius: scene.particle_radius,
                particles: number("particles") as u64,
                steps: number("steps") as u64,
                simulated: number("simulated_s"),
                wall: number("wall_s"),
                ns_per_particle_step: number("ns_per_particle_step"),
                iterations: number("iterations"),
                max_density_error: number("max_density_error"),
                front_error,
            });
        }
    }
    Ok(results)
}
