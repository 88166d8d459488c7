//! Anisotropic kernels after Yu & Turk 2013 ("Reconstructing surfaces of particle-based fluids
//! using anisotropic kernels"): per particle, a weighted PCA of its neighbourhood stretches the
//! smoothing kernel along the local fluid sheet and squeezes it across, so flat surfaces come out
//! flat and thin sheets stay closed; Laplacian smoothing of the kernel centres removes the
//! lattice bumps.
//!
//! With neighbourhood radius r_a and weights w_ij = 1 - (|x_ij| / r_a)^3:
//!
//!   x^w_i  = sum_j w_ij x_j / sum_j w_ij                              (weighted mean)
//!   x_bar_i = (1 - lambda) x_i + lambda x^w_i                          (smoothed centre)
//!   C_i    = sum_j w_ij (x_j - x^w_i)(x_j - x^w_i)^T / sum_j w_ij      (covariance, m^2)
//!   C_i    = R diag(s1, s2, s3) R^T,  s1 >= s2 >= s3
//!   S_i    = k_s diag(s1, max(s2, s1/k_r), max(s3, s1/k_r))   if N_i >= N_eps
//!          = k_n I                                               otherwise (isolated particles)
//!   G_i    = (1/h) R S_i^-1 R^T                                           (1/m)
//!   W(x, G_i) = det(G_i) P(|G_i x|)
//!
//! with h the kernel support and P the cubic spline of unit support.
//!
//! Plain Laplacian smoothing pulls a flat surface inwards by lambda |x^w - x| (about 1.5 r with the
//! default radius), which shrank a ball of particles by 20 % in volume. The centres are therefore
//! smoothed relative to a flat surface: the offset a perfect lattice half-space would have (found
//! once per parameter set, like k_s) is removed from surface particles, blended in by a smoothstep
//! of |x^w - x| between a quarter and three quarters of that offset.
//!
//! The scale k_s is **derived**
//! (not the hard-coded 1400 of the paper, which only fits the paper's units): k_s = 1 / s1 of a
//! full lattice neighbourhood of spacing 2r, so that G = I / h inside the bulk and the
//! anisotropic field equals the isotropic one there.

use crate::primitives::kernel::CubicSpline;
use crate::primitives::neighbors::{self, Grid};
use crate::surface::eigen::symmetric_eigen;
use crate::surface::SurfaceParams;
use crate::{Mat3, Real, Vec3};
use glam::{DMat3, DVec3};
use rayon::prelude::*;

/// Per-particle kernels of the surface field.
#[derive(Clone, Debug, Default)]
pub struct ParticleKernels {
    /// Kernel centres (m): smoothed for anisotropic kernels, the positions for isotropic ones.
    pub center: Vec<Vec3>,
    /// Particle volumes V_j = 1 / sum_k W(|x_jk|) (m^3), so that the field is ~1 in the bulk.
    pub volume: Vec<Real>,
    /// G_j (1/m); `None` for isotropic kernels (G = I / h).
    pub g: Option<Vec<Mat3>>,
    /// det(G_j) (1/m^3).
    pub det: Vec<Real>,
    /// Half extent of each kernel's support along x, y, z (m).
    pub extent: Vec<Vec3>,
    /// Longest semi-axis of each kernel's support (m): h for isotropic kernels, h max_k s_k for
    /// anisotropic ones. Every point the kernel reaches lies within it of the centre.
    pub radius: Vec<Real>,
    /// 1/h = det(G)^(1/3) of each isotropic kernel (1/m), where G = I / h; empty for
    /// anisotropic kernels.
    pub inv_h: Vec<Real>,
    /// Whether each particle lies near the surface: fewer neighbours within the kernel support
    /// than 95 % of a full lattice neighbourhood (the top layer or two). Blocks reached only by
    /// other particles' kernels are taken as inside the fluid; `field::sample` verifies that
    /// against the sampled blocks around them and samples any it cannot confirm.
    pub surface: Vec<bool>,
}

/// Weighted covariance of a neighbourhood and its weighted mean, relative to `center`.
fn covariance(points: &[Vec3], grid: &Grid, x: Vec3, ra: Real) -> (DVec3, DMat3, f64, usize) {
    let ra2 = ra * ra;
    let (mut sw, mut sx, mut sxx, mut n) = (0.0f64, DVec3::ZERO, DMat3::ZERO, 0usize);
    grid.visit(points, x, ra2, |_, d, r2| {
        let q = (r2.sqrt() / ra) as f64;
        let w = 1.0 - q * q * q;
        let rel = -DVec3::new(d.x as f64, d.y as f64, d.z as f64); // x_j - x
        sw += w;
        sx += rel * w;
        sxx += DMat3::from_cols(rel * rel.x, rel * rel.y, rel * rel.z) * w;
        n += 1;
    });
    let mean = sx / sw;
    let cov = sxx * (1.0 / sw) - DMat3::from_cols(mean * mean.x, mean * mean.y, mean * mean.z);
    (mean, cov, sw, n)
}

/// Number of lattice sites of spacing `spacing` within radius `ra` of a site (self included).
pub fn bulk_count(spacing: f64, ra: f64) -> usize {
    let n = (ra / spacing).ceil() as i64;
    let mut c = 0;
    for i in -n..=n {
        for j in -n..=n {
            for k in -n..=n {
                if (((i * i + j * j + k * k) as f64) * spacing * spacing) < ra * ra {
                    c += 1;
                }
            }
        }
    }
    c
}

/// k_s: the inverse largest covariance eigenvalue of a full lattice neighbourhood of spacing
/// `spacing` within radius `ra` (a particle of the bulk gets G = I / h).
pub fn bulk_scale(spacing: f64, ra: f64) -> f64 {
    let n = (ra / spacing).ceil() as i64 + 1;
    let mut pts = Vec::new();
    for i in -n..=n {
        for j in -n..=n {
            for k in -n..=n {
                pts.push(Vec3::new(i as Real, j as Real, k as Real) * spacing as Real);
            }
        }
    }
    let pts = neighbors::permute(&pts, &neighbors::z_order(&pts, ra as Real));
    let grid = Grid::build(&pts, ra as Real);
    let (_, cov, _, _) = covariance(&pts, &grid, Vec3::ZERO, ra as Real);
    1.0 / symmetric_eigen(cov).0.x
}

/// |x^w - x| of a particle in the top layer of a flat lattice half-space of spacing `spacing`:
/// how far plain Laplacian smoothing would pull a perfectly flat surface inwards (m).
pub fn flat_offset(spacing: f64, ra: f64) -> f64 {
    let n = (ra / spacing).ceil() as i64 + 1;
    let mut pts = Vec::new();
    for i in -n..=n {
        for j in -n..=n {
            for k in -n..=0 {
                pts.push(Vec3::new(i as Real, j as Real, k as Real) * spacing as Real);
            }
        }
    }
    let pts = neighbors::permute(&pts, &neighbors::z_order(&pts, ra as Real));
    let grid = Grid::build(&pts, ra as Real);
    covariance(&pts, &grid, Vec3::ZERO, ra as Real).0.length()
}

/// Smoothstep from 0 at `a` to 1 at `b`.
fn smoothstep(a: f64, b: f64, x: f64) -> f64 {
    let t = ((x - a) / (b - a)).clamp(0.0, 1.0);
    t * t * (3.0 - 2.0 * t)
}

/// The kernels of `points` (already in z-order for cell size `p.anisotropy_radius()`).
pub fn kernels(points: &[Vec3], p: &SurfaceParams) -> ParticleKernels {
    let h = p.support_radius() as Real;
    let iso = CubicSpline::new(h);
    let ra = p.anisotropy_radius() as Real;
    let cell = ra.max(h);
    let grid = Grid::build(points, cell);
    let (volume, counts): (Vec<Real>, Vec<usize>) = points
        .par_iter()
        .with_min_len(256)
        .map(|&x| {
            let (mut s, mut n) = (0.0, 0usize);
            grid.visit(points, x, h * h, |_, _, r2| {
                n += 1;
                s += iso.w(r2.sqrt());
            });
            (1.0 / s.max(iso.w_zero()), n)
        })
        .unzip();
    // 95 % of a full lattice neighbourhood flags the top layer or two; whatever this misses is
    // caught by the verification of the inside blocks in `field::sample`.
    let full = 0.95 * bulk_count(2.0 * p.particle_radius, h as f64) as f64;
    let surface: Vec<bool> = counts.iter().map(|&n| (n as f64) < full).collect();
    if !p.anisotropic {
        let e = Vec3::splat(h);
        let det = 1.0 / (h * h * h);
        return ParticleKernels {
            center: points.to_vec(),
            volume,
            g: None,
            det: vec![det; points.len()],
            extent: vec![e; points.len()],
            radius: vec![h; points.len()],
            inv_h: vec![det.cbrt(); points.len()],
            surface,
        };
    }
    let ks = bulk_scale(2.0 * p.particle_radius, ra as f64);
    let flat = flat_offset(2.0 * p.particle_radius, ra as f64);
    let per: Vec<(Vec3, Mat3, Real, Vec3, Real)> = points
        .par_iter()
        .with_min_len(128)
        .map(|&x| {
            let (mean, cov, _, n) = covariance(points, &grid, x, ra);
            let xd = DVec3::new(x.x as f64, x.y as f64, x.z as f64);
            // Laplacian smoothing of the centre, minus the inward pull a flat surface would get:
            // surface particles (one-sided neighbourhood, |o| near the flat-surface offset) move
            // by their deviation from a flat surface only, so bumps and pits are smoothed and
            // the surface does not shrink; interior particles are smoothed plainly.
            let o = mean.length();
            let correction = if o > 0.0 {
                mean * (flat / o * smoothstep(0.25 * flat, 0.75 * flat, o))
            } else {
                DVec3::ZERO
            };
            let center = xd + (mean - correction) * p.lambda;
            let (rot, s) = if n >= p.n_eps {
                let (l, r) = symmetric_eigen(cov);
                let s1 = l.x.max(1e-30);
                let floor = s1 / p.k_r;
                (r, DVec3::new(s1, l.y.max(floor), l.z.max(floor)) * ks)
            } else {
                (DMat3::IDENTITY, DVec3::splat(p.k_n))
            };
            let hd = h as f64;
            let g = rot * DMat3::from_diagonal(DVec3::ONE / (s * hd)) * rot.transpose();
            let det = 1.0 / (hd * hd * hd * s.x * s.y * s.z);
            // Support {r : |G r| < 1} = { h R diag(s) u : |u| < 1 }: extent along axis a is
            // h sqrt(sum_k (R_ak s_k)^2).
            let m = rot * DMat3::from_diagonal(s);
            let ext = DVec3::new(m.row(0).length(), m.row(1).length(), m.row(2).length()) * hd;
            let c = Vec3::new(center.x as Real, center.y as Real, center.z as Real);
            let ga = Mat3::from_cols_array(&g.to_cols_array().map(|v| v as Real));
            (
                c,
                ga,
                det as Real,
                Vec3::new(ext.x as Real, ext.y as Real, ext.z as Real),
                (hd * s.max_element()) as Real,
            )
        })
        .collect();
    let mut k = ParticleKernels {
        volume,
        surface,
        ..Default::default()
    };
    let mut gs = Vec::with_capacity(per.len());
    for (c, g, d, e, r) in per {
        k.center.push(c);
        gs.push(g);
        k.det.push(d);
        k.extent.push(e);
        k.radius.push(r);
    }
    k.g = Some(gs);
    k
}

/// The unit-support cubic spline P(q) (8/pi normalisation): W(x, G) = det(G) P(|G x|).
#[inline(always)]
pub fn unit_cubic(q: Real) -> Real {
    const K: Real = 8.0 / std::f64::consts::PI as Real;
    if q <= 0.5 {
        K * (6.0 * q * q * q - 6.0 * q * q + 1.0)
    } else if q < 1.0 {
        let t = 1.0 - q;
        2.0 * K * t * t * t
    } else {
        0.0
    }
}
