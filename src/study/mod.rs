//! `rankine study`: runs the variants of a base scene, measures them and charts the results.
//!
//! Output folder layout (`OUT` is the study's `output`):
//!
//! * `OUT/variants/NAME/`: each variant's frame cache, exactly as `rankine simulate` writes it
//!   (resumable; a finished variant is skipped). A variant that went unstable keeps its good
//!   frames and an `UNSTABLE` file with the message; it is recorded, not retried, until
//!   `--force`.
//! * `OUT/study.csv`: one row per variant (columns in [`STUDY_HEADER`]).
//! * `OUT/series.csv`: every variant's per-frame series in long form ([`SERIES_HEADER`]).
//! * `OUT/charts/*.png|svg`: the charts the study lists.

pub mod charts;
pub mod metrics;
pub mod peer;
pub mod spec;

use crate::cache::atomic::write_bytes as write_atomic;
use crate::scene::Scene;
use crate::simulate::{self, Mode, SimulateError};
use crate::stop::StopToken;
use metrics::Series;
pub use spec::{load, ChartKind, Study, StudyError, Variant};
use std::path::{Path, PathBuf};

/// Columns of `study.csv` (a contract; new columns are only ever appended).
///
/// `status` is `ok`, `unstable` (frames up to the failure are measured) or `peer` (a
/// SPlisHSPlasH run); `tolerance` is the pressure solver's mean-compression tolerance
/// (fraction); `wall_per_simulated_second` is the summed frame wall time over the simulated
/// time; `ns_per_particle_step` the same per fluid-particle step; density errors are measured
/// fractions (max over the run, and the mean over frames of the per-step average);
/// `front_error` the mean relative error against Martin & Moyce for T <= 3 (fraction, empty
/// without `[front]`); energies (J): `kinetic_*` linear, `rotational_max`, `total_*` (the sum of
/// kinetic, rotational and potential) with `total_rise` = max over frames minus the initial value;
/// vorticity (1/s): the mean over frames of the mean |omega|, the largest 99th percentile, and
/// the mean over frames of the wake box's mean |omega| (empty without `[wake]`);
/// `frame_density_error` the largest compression at the output frames (fraction; only with the
/// speed-accuracy chart, where it is compared with the peer's, sampled the same way); `shifting`
/// the particle shifting coefficient `solver.shifting` (0: off; empty for a peer).
pub const STUDY_HEADER: &str = "variant,label,status,turbulence,solver,tolerance,resolution,particle_radius,particles,end_time,simulated_time,steps,wall_seconds,wall_per_simulated_second,ns_per_particle_step,pressure_iterations,avg_density_error,max_density_error,front_error,kinetic_initial,kinetic_max,kinetic_final,rotational_max,total_initial,total_final,total_rise,vorticity_mean_avg,vorticity_p99_max,wake_vorticity_mean,frame_density_error,shifting";

/// Columns of `series.csv`: one row per variant and frame; `front` is Z = front / width and
/// `wake_vorticity` the wake box's mean |omega| (1/s), empty when not measured.
pub const SERIES_HEADER: &str = "variant,time,kinetic_energy,rotational_energy,potential_energy,total_energy,vorticity_mean,vorticity_p99,front,wake_vorticity,wall_seconds";

/// What a study measured of one variant.
#[derive(Clone, Debug, Default)]
pub struct VariantResult {
    /// Variant name.
    pub name: String,
    /// Legend text.
    pub label: String,
    /// `None` when the run finished; the instability message otherwise.
    pub unstable: Option<String>,
    /// The variant's scene.
    pub turbulence: String,
    /// Pressure solver.
    pub solver: String,
    /// Pressure solver tolerance (fraction).
    pub tolerance: f64,
    /// Particle shifting coefficient `solver.shifting` (0: off).
    pub shifting: f64,
    /// Resolution factor.
    pub resolution: f64,
    /// Particle radius (m).
    pub particle_radius: f64,
    /// Requested end time (s).
    pub end_time: f64,
    /// Per-frame series.
    pub series: Series,
    /// Dam-break front per frame, (t, Z).
    pub front: Vec<(f64, f64)>,
    /// Mean relative front error (fraction).
    pub front_error: Option<f64>,
    /// Wake vorticity per frame, (t, mean |omega|, particles).
    pub wake: Vec<(f64, f64, usize)>,
    /// Largest compression at the output frames (fraction), for the speed-accuracy chart.
    pub frame_density_error: Option<f64>,
}

/// Options of a study run.
#[derive(Clone, Debug, Default)]
pub struct StudyOptions {
    /// Run only this variant (and draw no charts): one task of a farm's job array.
    pub only: Option<String>,
    /// Run no simulation: measure what the caches hold and draw the charts.
    pub charts_only: bool,
    /// Start every variant over (deletes their caches).
    pub force: bool,
    /// Raised to stop after the frame in progress.
    pub stop: StopToken,
}

/// Progress events of a study run.
pub enum Event<'a> {
    /// A variant starts (or resumes) simulating.
    Start {
        /// Variant.
        variant: &'a Variant,
        /// Its scene.
        scene: &'a Scene,
        /// Its cache.
        dir: &'a Path,
    },
    /// A frame of the running variant is written.
    Frame(&'a simulate::FrameProgress),
    /// A variant is finished, complete or unstable.
    Done {
        /// Variant.
        variant: &'a Variant,
        /// True when it was already complete before this run.
        skipped: bool,
        /// The instability message, if it went unstable.
        unstable: Option<&'a str>,
    },
}

/// A study run failed.
#[derive(Debug, thiserror::Error)]
pub enum RunError {
    /// Another process writes the study folder.
    #[error(transparent)]
    Lock(#[from] crate::lock::LockError),
    /// The study file or a variant's scene is invalid.
    #[error(transparent)]
    Study(#[from] StudyError),
    /// A variant cannot be simulated (other than going unstable).
    #[error("variant `{variant}`: {source}")]
    Simulate {
        /// Variant.
        variant: String,
        /// Cause (boxed: a simulation error is large).
        source: Box<SimulateError>,
    },
    /// Reading results or writing outputs failed.
    #[error("{0}")]
    Output(String),
}

/// What a study run produced.
#[derive(Debug, Default)]
pub struct Report {
    /// `study.csv`, when written.
    pub table: Option<PathBuf>,
    /// Chart files written.
    pub charts: Vec<PathBuf>,
    /// Variants measured.
    pub variants: usize,
    /// Variants that went unstable.
    pub unstable: Vec<String>,
    /// Notes (e.g. why the peer points are missing).
    pub notes: Vec<String>,
}

/// The cache folder of variant `name`.
pub fn variant_dir(out: &Path, name: &str) -> PathBuf {
    out.join("variants").join(name)
}

const UNSTABLE_FILE: &str = "UNSTABLE";

/// Runs `study` (read from `study_path`) into `out`.
pub fn run(
    study: &Study,
    study_path: &Path,
    out: &Path,
    opts: &StudyOptions,
    progress: &mut dyn FnMut(Event),
) -> Result<Report, RunError> {
    if let Some(only) = &opts.only {
        if !study.variants.iter().any(|v| &v.name == only) {
            return Err(StudyError::Invalid {
                path: study_path.to_path_buf(),
                message: format!("no variant is named `{only}`"),
                fix: format!(
                    "use one of: {}",
                    study
                        .variants
                        .iter()
                        .map(|v| v.name.as_str())
                        .collect::<Vec<_>>()
                        .join(", ")
                ),
            }
            .into());
        }
    }
    // Every variant's scene is checked before anything runs.
    let scenes: Vec<Scene> = study
        .variants
        .iter()
        .map(|v| study.variant_scene(v, study_path))
        .collect::<Result<_, _>>()?;
    let mut report = Report::default();
    std::fs::create_dir_all(out)
        .map_err(|e| RunError::Output(format!("{}: {e}", out.display())))?;
    // One variant (a farm task) writes only its own cache, which simulate::run locks; the whole
    // study also writes the tables, charts and peer results here.
    let _lock = match opts.only {
        Some(_) => None,
        None => Some(crate::lock::OutputLock::exclusive(out)?),
    };
    if !opts.charts_only {
        for (v, scene) in study.variants.iter().zip(&scenes) {
            if opts.only.as_ref().is_some_and(|o| o != &v.name) {
                continue;
            }
            let dir = variant_dir(out, &v.name);
            simulate_variant(v, scene, &dir, opts.force, &opts.stop, progress)?;
        }
    }
    if opts.only.is_some() {
        return Ok(report);
    }
    let mut results = Vec::new();
    for (v, scene) in study.variants.iter().zip(&scenes) {
        let dir = variant_dir(out, &v.name);
        if !crate::cache::CacheDir::new(&dir).stats_path().exists() {
            report.notes.push(format!(
                "variant `{}` has no results yet in {}",
                v.name,
                dir.display()
            ));
            continue;
        }
        let r = measure(study, v, scene, &dir).map_err(RunError::Output)?;
        if r.unstable.is_some() {
            report.unstable.push(v.name.clone());
        }
        results.push(r);
    }
    report.variants = results.len();
    let peers = if study.charts.contains(&ChartKind::SpeedAccuracy) && study.peer.is_some() {
        match peer::run_all(study, &scenes[0], out, opts.force) {
            Ok(p) => p,
            Err(note) => {
                report.notes.push(note);
                Vec::new()
            }
        }
    } else {
        Vec::new()
    };
    let table = out.join("study.csv");
    write_atomic(&table, study_table(&results, &peers).as_bytes())
        .map_err(|e| RunError::Output(format!("{}: {e}", table.display())))?;
    report.table = Some(table);
    let series = out.join("series.csv");
    write_atomic(&series, series_table(&results).as_bytes())
        .map_err(|e| RunError::Output(format!("{}: {e}", series.display())))?;
    if results.is_empty() {
        return Ok(report);
    }
    let dir = out.join("charts");
    for kind in &study.charts {
        let title = &study.name;
        let files = match kind {
            ChartKind::Energy => charts::energy(&dir, title, &results),
            ChartKind::EnergySplit => charts::energy_split(&dir, title, &results),
            ChartKind::Sweep => charts::sweep(&dir, title, &results),
            ChartKind::Wake => charts::wake(&dir, title, &results),
            ChartKind::SpeedAccuracy => {
                charts::speed_accuracy(&dir, title, &speed_points(&results, &peers))
            }
            ChartKind::VorticityCost => charts::vorticity_cost(
                &dir,
                title,
                &vorticity_points(&results),
                study.wake.is_some(),
                study.reference.as_ref(),
            ),
        }
        .map_err(RunError::Output)?;
        report.charts.extend(files);
    }
    Ok(report)
}

/// Simulates one variant into `dir` (resuming), recording an instability instead of failing.
fn simulate_variant(
    v: &Variant,
    scene: &Scene,
    dir: &Path,
    force: bool,
    stop: &StopToken,
    progress: &mut dyn FnMut(Event),
) -> Result<(), RunError> {
    let marker = dir.join(UNSTABLE_FILE);
    if !force {
        if let Ok(message) = std::fs::read_to_string(&marker) {
            progress(Event::Done {
                variant: v,
                skipped: true,
                unstable: Some(message.trim()),
            });
            return Ok(());
        }
    }
    progress(Event::Start {
        variant: v,
        scene,
        dir,
    });
    let mode = if force { Mode::Force } else { Mode::Resume };
    let label = PathBuf::from(format!("variant {}", v.name));
    match simulate::run(scene, &label, dir, mode, stop, &mut |p| {
        progress(Event::Frame(p))
    }) {
        Ok(s) => {
            if force {
                let _ = std::fs::remove_file(&marker);
            }
            progress(Event::Done {
                variant: v,
                skipped: s.already_complete,
                unstable: None,
            });
            Ok(())
        }
        Err(SimulateError::Unstable { cause, kept, .. }) => {
            let message = format!("{cause} (frames 0..={kept} kept)");
            write_atomic(&marker, message.as_bytes())
                .map_err(|e| RunError::Output(format!("{}: {e}", marker.display())))?;
            progress(Event::Done {
                variant: v,
                skipped: false,
                unstable: Some(&message),
            });
            Ok(())
        }
        Err(source) => Err(RunError::Simulate {
            variant: v.name.clone(),
            source: Box::new(source),
        }),
    }
}

/// Measures the cache of variant `v` at `dir`.
fn measure(study: &Study, v: &Variant, scene: &Scene, dir: &Path) -> Result<VariantResult, String> {
    let series = metrics::read_series(dir)?;
    let g = glam::DVec3::from_array(scene.gravity).length();
    let frames = metrics::frame_measures(
        dir,
        &series.time,
        study.front.as_ref().map(|f| (f, scene.particle_radius)),
        study.wake.as_ref(),
        study
            .charts
            .contains(&ChartKind::SpeedAccuracy)
            .then_some(scene.rest_density),
    )?;
    let front_error = study
        .front
        .as_ref()
        .and_then(|f| metrics::front_error(&frames.front, f.width, g).map(|e| e.0));
    Ok(VariantResult {
        frame_density_error: frames.density_error,
        name: v.name.clone(),
        label: v.label().to_string(),
        unstable: std::fs::read_to_string(dir.join(UNSTABLE_FILE))
            .ok()
            .map(|s| s.trim().to_string()),
        turbulence: enum_name(&scene.turbulence.model),
        solver: enum_name(&scene.solver.kind),
        tolerance: scene.solver.max_avg_density_error,
        shifting: scene.solver.shifting,
        resolution: v.resolution.unwrap_or(study.resolution),
        particle_radius: scene.particle_radius,
        end_time: scene.output.end_time,
        series,
        front: frames.front,
        front_error,
        wake: frames.wake,
    })
}

/// The TOML spelling of a scene enum value.
fn enum_name<T: serde::Serialize>(value: &T) -> String {
    toml::Value::try_from(value)
        .ok()
        .and_then(|v| v.as_str().map(str::to_string))
        .unwrap_or_default()
}

fn opt(v: Option<f64>) -> String {
    v.map(|x| format!("{x:.6e}")).unwrap_or_default()
}

fn max_of(v: &[f64]) -> f64 {
    v.iter().copied().fold(f64::NAN, f64::max)
}

fn mean_of(v: &[f64]) -> f64 {
    if v.is_empty() {
        f64::NAN
    } else {
        v.iter().sum::<f64>() / v.len() as f64
    }
}

/// Wall seconds per simulated second and ns per fluid-particle step of a variant.
fn cost(s: &Series) -> (f64, f64, f64, f64) {
    let wall: f64 = s.wall.iter().sum();
    let steps: f64 = s.steps.iter().sum();
    let particle_steps: f64 = s.steps.iter().zip(&s.particles).map(|(a, b)| a * b).sum();
    let simulated = s.time.last().copied().unwrap_or(0.0) - s.time.first().copied().unwrap_or(0.0);
    (
        wall,
        steps,
        if simulated > 0.0 {
            wall / simulated
        } else {
            f64::NAN
        },
        if particle_steps > 0.0 {
            wall * 1e9 / particle_steps
        } else {
            f64::NAN
        },
    )
}

fn study_table(results: &[VariantResult], peers: &[peer::PeerResult]) -> String {
    let mut text = String::from(STUDY_HEADER);
    text.push('\n');
    for r in results {
        let s = &r.series;
        let (wall, steps, per_second, ns) = cost(s);
        let iterations = if steps > 0.0 {
            s.pressure_iterations
                .iter()
                .zip(&s.steps)
                .map(|(i, n)| i * n)
                .sum::<f64>()
                / steps
        } else {
            0.0
        };
        let first = |v: &[f64]| v.first().copied().unwrap_or(f64::NAN);
        let last = |v: &[f64]| v.last().copied().unwrap_or(f64::NAN);
        let wake =
            (!r.wake.is_empty()).then(|| mean_of(&r.wake.iter().map(|w| w.1).collect::<Vec<_>>()));
        let fields = [
            r.name.clone(),
            csv_text(&r.label),
            if r.unstable.is_some() {
                "unstable"
            } else {
                "ok"
            }
            .to_string(),
            r.turbulence.clone(),
            r.solver.clone(),
            format!("{}", r.tolerance),
            format!("{}", r.resolution),
            format!("{}", r.particle_radius),
            format!("{}", last(&s.particles)),
            format!("{}", r.end_time),
            format!("{}", last(&s.time)),
            format!("{steps}"),
            format!("{wall:.3}"),
            format!("{per_second:.4}"),
            format!("{ns:.1}"),
            format!("{iterations:.3}"),
            format!("{:.6e}", mean_of(&s.avg_density_error)),
            format!("{:.6e}", max_of(&s.max_density_error)),
            opt(r.front_error),
            format!("{:.6e}", first(&s.kinetic)),
            format!("{:.6e}", max_of(&s.kinetic)),
            format!("{:.6e}", last(&s.kinetic)),
            format!("{:.6e}", max_of(&s.rotational)),
            format!("{:.6e}", first(&s.total)),
            format!("{:.6e}", last(&s.total)),
            format!("{:.6e}", max_of(&s.total) - first(&s.total)),
            format!("{:.6e}", mean_of(&s.vorticity_mean)),
            format!("{:.6e}", max_of(&s.vorticity_p99)),
            opt(wake),
            opt(r.frame_density_error),
            format!("{}", r.shifting),
        ];
        text.push_str(&fields.join(","));
        text.push('\n');
    }
    let columns: Vec<&str> = STUDY_HEADER.split(',').collect();
    for p in peers {
        let mut fields = vec![String::new(); columns.len()];
        for (name, value) in [
            ("variant", p.name.clone()),
            ("label", csv_text(&p.tool)),
            ("status", "peer".into()),
            ("turbulence", "none".into()),
            ("solver", p.method.clone()),
            ("tolerance", format!("{}", p.tolerance)),
            ("particle_radius", format!("{}", p.particle_radius)),
            ("particles", format!("{}", p.particles)),
            ("simulated_time", format!("{}", p.simulated)),
            ("steps", format!("{}", p.steps)),
            ("wall_seconds", format!("{:.3}", p.wall)),
            (
                "wall_per_simulated_second",
                format!("{:.4}", p.wall / p.simulated),
            ),
            (
                "ns_per_particle_step",
                format!("{:.1}", p.ns_per_particle_step),
            ),
            ("pressure_iterations", format!("{:.3}", p.iterations)),
            ("front_error", opt(p.front_error)),
            (
                "frame_density_error",
                format!("{:.6e}", p.max_density_error),
            ),
        ] {
            let k = columns
                .iter()
                .position(|c| *c == name)
                .expect("a study.csv column");
            fields[k] = value;
        }
        text.push_str(&fields.join(","));
        text.push('\n');
    }
    text
}

fn csv_text(s: &str) -> String {
    if s.contains([',', '"', '\n']) {
        format!("\"{}\"", s.replace('"', "\"\""))
    } else {
        s.to_string()
    }
}

fn series_table(results: &[VariantResult]) -> String {
    let mut text = String::from(SERIES_HEADER);
    text.push('\n');
    for r in results {
        let s = &r.series;
        for k in 0..s.time.len() {
            let front = r
                .front
                .get(k)
                .map(|f| format!("{:.6}", f.1))
                .unwrap_or_default();
            let wake = r
                .wake
                .get(k)
                .map(|w| format!("{:.6e}", w.1))
                .unwrap_or_default();
            text.push_str(&format!(
                "{},{},{:.9e},{:.9e},{:.9e},{:.9e},{:.6e},{:.6e},{front},{wake},{:.4}\n",
                r.name,
                s.time[k],
                s.kinetic[k],
                s.rotational[k],
                s.potential[k],
                s.total[k],
                s.vorticity_mean[k],
                s.vorticity_p99[k],
                s.wall[k]
            ));
        }
    }
    text
}

/// One point per stable variant: its cost and what it retained, the mean wake vorticity
/// (1/s) with a `[wake]` box, otherwise the kinetic energy at the end over the start (a
/// decaying flow such as the Taylor-Green vortex). A variant whose peak kinetic energy exceeds
/// every plain (`turbulence = none`) variant's by more than 10 % gained energy it was never
/// given: it is marked and kept off the Pareto front, since what it shows is not retained.
fn vorticity_points(results: &[VariantResult]) -> Vec<charts::VorticityPoint> {
    let peak = |r: &VariantResult| r.series.kinetic.iter().copied().fold(f64::NAN, f64::max);
    let plain_peak = results
        .iter()
        .filter(|r| r.unstable.is_none() && r.turbulence == "none")
        .map(peak)
        .fold(f64::NAN, f64::max);
    results
        .iter()
        .filter(|r| r.unstable.is_none())
        .filter_map(|r| {
            let (_, _, per_second, _) = cost(&r.series);
            let retained = if r.wake.is_empty() {
                let k = &r.series.kinetic;
                let (first, last) = (*k.first()?, *k.last()?);
                (first > 0.0).then(|| last / first)?
            } else {
                mean_of(&r.wake.iter().map(|w| w.1).collect::<Vec<_>>())
            };
            let gains_energy = plain_peak.is_finite() && peak(r) > 1.1 * plain_peak;
            Some(charts::VorticityPoint {
                group: r.turbulence.clone(),
                tag: if gains_energy {
                    format!("{} (gains energy)", r.label)
                } else {
                    r.label.clone()
                },
                cost: per_second,
                retained,
                gains_energy,
            })
        })
        .collect()
}

fn speed_points(results: &[VariantResult], peers: &[peer::PeerResult]) -> Vec<charts::SpeedPoint> {
    let ours = results.iter().filter(|r| r.unstable.is_none()).map(|r| {
        let (_, _, per_second, _) = cost(&r.series);
        charts::SpeedPoint {
            group: format!("rankine {}", r.solver.to_uppercase()),
            tag: format!("{:.2}% x{}", 100.0 * r.tolerance, r.resolution),
            cost: per_second,
            density_error: 100.0 * r.frame_density_error.unwrap_or(f64::NAN),
            front_error: r.front_error.map(|e| 100.0 * e).unwrap_or(f64::NAN),
        }
    });
    let theirs = peers.iter().map(|p| charts::SpeedPoint {
        group: p.tool.clone(),
        tag: format!("{:.2}%", 100.0 * p.tolerance),
        cost: p.wall / p.simulated,
        density_error: 100.0 * p.max_density_error,
        front_error: p.front_error.map(|e| 100.0 * e).unwrap_or(f64::NAN),
    });
    ours.chain(theirs).collect()
}
