//! What a study measures in a variant's cache: the per-frame series of `stats.csv`, the
//! dam-break front and the wake vorticity read from the frames, and the summary row of
//! `study.csv`.

use crate::cache::CacheDir;
use crate::study::spec::{Front, Region};
use std::path::Path;

/// Martin & Moyce 1952, column width a = 2.25 in: (T, Z) with T = t sqrt(2 g / a) and
/// Z = front / a (digitised in pysph's `db_exp_data.py`).
pub const MARTIN_MOYCE: [(f64, f64); 6] = [
    (0.832, 1.217),
    (1.219, 1.474),
    (1.997, 2.292),
    (2.547, 2.995),
    (3.345, 4.134),
    (4.034, 4.944),
];

/// Linear interpolation of `data` (sorted by the first coordinate) at `t`; None outside.
pub fn interpolate(data: &[(f64, f64)], t: f64) -> Option<f64> {
    data.windows(2)
        .find(|w| w[0].0 <= t && t <= w[1].0)
        .map(|w| w[0].1 + (w[1].1 - w[0].1) * (t - w[0].0) / (w[1].0 - w[0].0))
}

/// The per-frame columns of `stats.csv` a study uses.
#[derive(Clone, Debug, Default)]
pub struct Series {
    /// Frame time (s).
    pub time: Vec<f64>,
    /// Linear kinetic energy (J).
    pub kinetic: Vec<f64>,
    /// Rotational kinetic energy (J).
    pub rotational: Vec<f64>,
    /// Potential energy (J).
    pub potential: Vec<f64>,
    /// Total energy (J).
    pub total: Vec<f64>,
    /// Mean |omega| (1/s).
    pub vorticity_mean: Vec<f64>,
    /// 99th percentile of |omega| (1/s).
    pub vorticity_p99: Vec<f64>,
    /// Wall time of each frame (s).
    pub wall: Vec<f64>,
    /// Steps of each frame.
    pub steps: Vec<f64>,
    /// Particles at each frame.
    pub particles: Vec<f64>,
    /// Mean measured compression of each frame (fraction).
    pub avg_density_error: Vec<f64>,
    /// Largest measured compression of each frame (fraction).
    pub max_density_error: Vec<f64>,
    /// Mean pressure iterations per step of each frame.
    pub pressure_iterations: Vec<f64>,
}

/// Reads the series of the cache at `dir`.
pub fn read_series(dir: &Path) -> Result<Series, String> {
    let path = CacheDir::new(dir).stats_path();
    let text = std::fs::read_to_string(&path).map_err(|e| format!("{}: {e}", path.display()))?;
    let mut lines = text.lines();
    let header: Vec<&str> = lines
        .next()
        .ok_or_else(|| format!("{}: empty file", path.display()))?
        .split(',')
        .collect();
    let col = |name: &str| {
        header.iter().position(|h| *h == name).ok_or_else(|| {
            format!(
                "{}: no column `{name}` (written by an older rankine; rerun the variant with --force)",
                path.display()
            )
        })
    };
    let names = [
        "time",
        "kinetic_energy",
        "rotational_energy",
        "potential_energy",
        "total_energy",
        "vorticity_mean",
        "vorticity_p99",
        "wall_seconds",
        "steps",
        "particles",
        "avg_density_error",
        "max_density_error",
        "pressure_iterations",
    ];
    let cols: Vec<usize> = names.iter().map(|n| col(n)).collect::<Result<_, _>>()?;
    let mut s = Series::default();
    for (k, line) in lines.enumerate() {
        let f: Vec<&str> = line.split(',').collect();
        let num = |c: usize| -> Result<f64, String> {
            f.get(c)
                .and_then(|v| v.parse().ok())
                .ok_or_else(|| format!("{}: line {}: bad number", path.display(), k + 2))
        };
        let v: Vec<f64> = cols.iter().map(|&c| num(c)).collect::<Result<_, _>>()?;
        for (dst, x) in [
            &mut s.time,
            &mut s.kinetic,
            &mut s.rotational,
            &mut s.potential,
            &mut s.total,
            &mut s.vorticity_mean,
            &mut s.vorticity_p99,
            &mut s.wall,
            &mut s.steps,
            &mut s.particles,
            &mut s.avg_density_error,
            &mut s.max_density_error,
            &mut s.pressure_iterations,
        ]
        .into_iter()
        .zip(v)
        {
            dst.push(x);
        }
    }
    Ok(s)
}

/// What the study reads from the cached frames (as opposed to `stats.csv`); each part is
/// measured only when asked for.
#[derive(Clone, Debug, Default)]
pub struct FrameMeasures {
    /// Front position Z = (max coordinate + r - origin) / width per frame, (t, Z).
    pub front: Vec<(f64, f64)>,
    /// Mean |omega| (1/s) of the particles inside the wake region per frame (0 when the region
    /// is empty), with the particle count inside: (t, mean, count).
    pub wake: Vec<(f64, f64, usize)>,
    /// Largest compression (rho - rho0) / rho0 over the particles of every frame: the
    /// frame-sampled error, measured the same way as a peer's (fraction).
    pub density_error: Option<f64>,
}

/// Reads every cached frame of `dir` once (frame k at `times[k]`) and measures the front
/// (`front`, particle radius `radius` m), the wake (`wake`) and, with `rho0` (kg/m^3), the
/// frame-sampled density error. Reads nothing when none is asked for.
pub fn frame_measures(
    dir: &Path,
    times: &[f64],
    front: Option<(&Front, f64)>,
    wake: Option<&Region>,
    rho0: Option<f64>,
) -> Result<FrameMeasures, String> {
    let mut out = FrameMeasures {
        density_error: rho0.map(|_| 0.0),
        ..Default::default()
    };
    if front.is_none() && wake.is_none() && rho0.is_none() {
        return Ok(out);
    }
    let cache = CacheDir::new(dir);
    let frames = cache.frames().map_err(|e| e.to_string())?;
    for (f, &t) in frames.iter().zip(times) {
        let cloud = cache.read_frame(*f).map_err(|e| e.to_string())?;
        if let Some((front, radius)) = front {
            let far = cloud
                .particles
                .iter()
                .map(|p| p.0[front.axis] as f64)
                .fold(f64::MIN, f64::max);
            out.front
                .push((t, (far + radius - front.origin) / front.width));
        }
        if let Some(region) = wake {
            let (mut sum, mut n) = (0.0, 0usize);
            for p in &cloud.particles {
                let x = [p.0[0] as f64, p.0[1] as f64, p.0[2] as f64];
                if (0..3).all(|d| region.min[d] <= x[d] && x[d] <= region.max[d]) {
                    let w = [p.0[8] as f64, p.0[9] as f64, p.0[10] as f64];
                    let m = (w[0] * w[0] + w[1] * w[1] + w[2] * w[2]).sqrt();
                    if m.is_finite() {
                        sum += m;
                        n += 1;
                    }
                }
            }
            out.wake
                .push((t, if n > 0 { sum / n as f64 } else { 0.0 }, n));
        }
        if let (Some(rho0), Some(worst)) = (rho0, out.density_error.as_mut()) {
            for p in &cloud.particles {
                *worst = worst.max((p.0[6] as f64 - rho0) / rho0);
            }
        }
    }
    Ok(out)
}

/// Mean relative error |Z - Z_mm| / Z_mm of the front against Martin & Moyce at their
/// measured times T <= 3 (front interpolated linearly between frames), and the number of
/// data points compared. None when the run does not reach the first data point.
pub fn front_error(front: &[(f64, f64)], width: f64, g: f64) -> Option<(f64, usize)> {
    let scale = (2.0 * g / width).sqrt();
    let z: Vec<(f64, f64)> = front.iter().map(|&(t, z)| (t * scale, z)).collect();
    let errors: Vec<f64> = MARTIN_MOYCE
        .iter()
        .filter(|d| d.0 <= 3.0)
        .filter_map(|&(tt, zm)| interpolate(&z, tt).map(|z| ((z - zm) / zm).abs()))
        .collect();
    (!errors.is_empty()).then(|| {
        (
            errors.iter().sum::<f64>() / errors.len() as f64,
            errors.len(),
        )
    })
}

/// The Pareto front of points (cost, error), both to minimise: indices of the points no other
/// point beats in both, sorted by cost.
pub fn pareto(points: &[(f64, f64)]) -> Vec<usize> {
    let mut idx: Vec<usize> = (0..points.len())
        .filter(|&i| points[i].0.is_finite() && points[i].1.is_finite())
        .collect();
    idx.sort_by(|&a, &b| {
        points[a]
            .0
            .total_cmp(&points[b].0)
            .then(points[a].1.total_cmp(&points[b].1))
    });
    let mut front = Vec::new();
    let mut best = f64::INFINITY;
    for i in idx {
        if points[i].1 < best {
            best = points[i].1;
            front.push(i);
        }
    }
    front
}
