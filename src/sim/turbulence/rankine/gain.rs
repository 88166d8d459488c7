//! The lattice feedback gain g(k) of the Rankine refinement, and the core radius r_c* at which
//! its peak is exactly 1.
//!
//! Feed a vorticity change that is one lattice mode, dOmega_j = A sin(k . x_j) with A
//! perpendicular to k (vorticity is solenoidal), through the refinement's induced velocity
//!
//!   dv_i = sum_j 1/2 min(1, r_c^2 / r_ij^2) dOmega_j x x_ij
//!
//! and measure the result with the SPH curl of Eq. (6),
//! curl(dv)_i = (m/rho_i) sum_j (dv_i - dv_j) x gradW_ij. On a cubic lattice of spacing d (the
//! seeding lattice, at rest density, so m/rho = V = 1/(W(0) + sum_y W(|y|))) both sums are
//! convolutions, and with the neighbour offsets y = x_j - x_i
//!
//!   P(k) = sum_y 1/2 min(1, r_c^2/|y|^2) y sin(k . y)     (m)
//!   Q(k) = sum_y gradW(y) sin(k . y)                      (1/m^4; gradW(y) = W'(|y|) y/|y|)
//!
//! give dv = -i (A x P) e^{ik.x} and curl(dv) = V (A x P) x Q e^{ik.x}
//! = V [P (A . Q) - A (P . Q)] e^{ik.x}. On the plane perpendicular to Q (which, by the
//! lattice's symmetry, is the plane of solenoidal A for the modes that matter) the map is the
//! scalar
//!
//!   g(k) = -V P(k) . Q(k),
//!
//! and its only other eigenvalue is 0. g is band-pass: 0 at k = 0 (a uniform change induces
//! nothing) and at the lattice cut-off (sin(k . y) = 0 on every site), with its peak near a
//! 4 d wavelength.
//!
//! Why it matters: the refinement gives back a fraction of what a step dissipated. If a mode
//! keeps the factor s of its refined vorticity over the step (0 < s <= 1), the dissipated
//! change is (1 - s) and the refinement returns g (1 - s) of it, so the step's factor becomes
//!
//!   s + g (1 - s)  in [s, 1]  for 0 <= g <= 1:
//!
//! an effective viscosity nu (1 - g) >= 0, the paper's own stability criterion (nu_t <= nu,
//! Sect. 5); for -1 <= g < 0 the factor lies in [2s - 1, s], extra damping, still of magnitude at
//! most 1. With |g| > 1 the same loop amplifies, with alternating sign when the pre-refinement
//! vorticity is kept as the previous state. Every neighbour of a lattice site lies at least d
//! away, so for r_c < d every term of P is 1/2 r_c^2 y/|y|^2 and g is exactly proportional to
//! r_c^2: with r_c* = 1 / sqrt(max_k |g_1(k)|), g_1 the gain at r_c = 1 m (formally), the core
//! radius r_c = beta r_c* has |g| <= beta^2 <= 1 at every wavenumber.

use crate::primitives::kernel::CubicSpline;
use crate::primitives::lattice::SiteNeighbourhood;
use glam::DVec3;
use std::f64::consts::PI;

/// The seeding lattice's site neighbourhood ([`SiteNeighbourhood`]) and the gain's analysis on it.
struct Lattice(SiteNeighbourhood);

impl Lattice {
    fn new(kernel: &CubicSpline, d: f64) -> Self {
        Self(SiteNeighbourhood::new(kernel, d))
    }

    /// g(k) for core radius squared `rc2` (m^2), with or without the pairs on the support sphere.
    fn gain_with(&self, k: DVec3, rc2: f64, with_edge: bool) -> f64 {
        let (mut p, mut q) = (DVec3::ZERO, DVec3::ZERO);
        let site = &self.0;
        for ((y, g), &on_edge) in site.offsets.iter().zip(&site.grad).zip(&site.edge) {
            if on_edge && !with_edge {
                continue;
            }
            let s = k.dot(*y).sin();
            let r2 = y.length_squared();
            let f = if r2 <= rc2 { 0.5 } else { 0.5 * rc2 / r2 };
            p += *y * (f * s);
            q += *g * s;
        }
        -site.volume * p.dot(q)
    }

    /// g(k) without the pairs on the support sphere (the neighbour search's strict r < h).
    fn gain(&self, k: DVec3, rc2: f64) -> f64 {
        self.gain_with(k, rc2, false)
    }

    /// The larger |g(k)| of the two outcomes for the pairs on the support sphere.
    fn worst(&self, k: DVec3, rc2: f64) -> f64 {
        let open = self.gain_with(k, rc2, false).abs();
        if self.0.edge.iter().any(|&e| e) {
            open.max(self.gain_with(k, rc2, true).abs())
        } else {
            open
        }
    }

    /// The largest |g(k)| (of either outcome on the support sphere) over the Brillouin zone
    /// [-pi/d, pi/d]^3 and the k where it is reached: a grid over the zone's irreducible wedge
    /// (kx >= ky >= kz >= 0; the lattice's cubic symmetry gives the rest), then a pattern search
    /// with halving steps from the best grid points.
    fn peak(&self, d: f64, rc2: f64) -> (f64, DVec3) {
        const N: usize = 16;
        let kmax = PI / d;
        let step = kmax / N as f64;
        let mut candidates: Vec<(f64, DVec3)> = Vec::new();
        for i in 1..=N {
            for j in 0..=i {
                for l in 0..=j {
                    let k = DVec3::new(i as f64, j as f64, l as f64) * step;
                    candidates.push((self.worst(k, rc2), k));
                }
            }
        }
        candidates.sort_by(|a, b| b.0.total_cmp(&a.0));
        let clamp = |k: DVec3| k.clamp(DVec3::splat(-kmax), DVec3::splat(kmax));
        let mut best = candidates[0];
        for &(g0, k0) in candidates.iter().take(4) {
            let (mut g, mut k, mut h) = (g0, k0, step);
            while h > 1e-7 * kmax {
                let mut moved = false;
                for axis in [DVec3::X, DVec3::Y, DVec3::Z] {
                    for sign in [-1.0, 1.0] {
                        let trial = clamp(k + axis * (sign * h));
                        let gt = self.worst(trial, rc2);
                        if gt > g {
                            (g, k, moved) = (gt, trial, true);
                        }
                    }
                }
                if !moved {
                    h *= 0.5;
                }
            }
            if g > best.0 {
                best = (g, k);
            }
        }
        best
    }
}

/// g(k) (dimensionless) of the refinement with core radius `rc` (m) on the seeding lattice of
/// spacing `spacing` (m) with `kernel`, for a solenoidal vorticity mode of wavenumber `k`
/// (rad/m), with neighbours strictly inside the support (pairs exactly on it left out).
pub fn gain(kernel: &CubicSpline, spacing: f64, rc: f64, k: DVec3) -> f64 {
    Lattice::new(kernel, spacing).gain(k, rc * rc)
}

/// The same with the pairs exactly on the support sphere kept (zero kernel weight, nonzero
/// Rankine weight): what the operator does when rounding puts them inside.
pub fn gain_with_edge(kernel: &CubicSpline, spacing: f64, rc: f64, k: DVec3) -> f64 {
    Lattice::new(kernel, spacing).gain_with(k, rc * rc, true)
}

/// The largest lattice gain magnitude |g| over all wavenumbers for core radius `rc` (m), and the
/// wavenumber (rad/m) where it is reached. (g is positive where it matters; the cubic spline at
/// some support factors has a small negative lobe, -0.19 at 3 r, which damps those modes a
/// little more and is harmless while |g| <= 1.)
pub fn peak_gain(kernel: &CubicSpline, spacing: f64, rc: f64) -> (f64, DVec3) {
    Lattice::new(kernel, spacing).peak(spacing, rc * rc)
}

/// r_c* (m): the core radius whose peak lattice gain magnitude is exactly 1, for `kernel` on the
/// lattice of spacing `spacing` (m). 0.899 r (0.45 d) for the cubic spline with support 4r; below one
/// spacing for every support factor the scene accepts (tested), where g scales with r_c^2, so it
/// follows from the peak gain at any core radius below one spacing.
pub fn unit_core_radius(kernel: &CubicSpline, spacing: f64) -> f64 {
    let probe = 0.5 * spacing;
    let (g, _) = Lattice::new(kernel, spacing).peak(spacing, probe * probe);
    probe / g.sqrt()
}

/// Brookshaw's Laplacian on the seeding lattice: the site neighbourhood and the weights
/// c(y) = -2 V y . gradW(y) / (|y|^2 + eta^2) (1/m^2; eta^2 = 0.01 h^2), one per offset.
struct Brookshaw {
    site: SiteNeighbourhood,
    c: Vec<f64>,
}

impl Brookshaw {
    fn new(kernel: &CubicSpline, spacing: f64) -> Self {
        let site = SiteNeighbourhood::new(kernel, spacing);
        let h = kernel.support() as f64;
        let c = site
            .offsets
            .iter()
            .zip(&site.grad)
            .map(|(y, g)| -2.0 * site.volume * y.dot(*g) / (y.length_squared() + 0.01 * h * h))
            .collect();
        Self { site, c }
    }

    /// lambda_B(k) = sum_y c(y) (1 - cos k.y) (1/m^2).
    fn symbol(&self, k: DVec3) -> f64 {
        self.site
            .offsets
            .iter()
            .zip(&self.c)
            .map(|(y, c)| c * (1.0 - k.dot(*y).cos()))
            .sum()
    }

    /// g_P(k) = V^2 |Q(k)|^2 / lambda_B(k); 0 at k = 0.
    fn gain(&self, k: DVec3) -> f64 {
        let lambda = self.symbol(k);
        if lambda <= 0.0 {
            return 0.0;
        }
        let q: DVec3 = self
            .site
            .offsets
            .iter()
            .zip(&self.site.grad)
            .map(|(y, g)| *g * k.dot(*y).sin())
            .sum();
        self.site.volume * self.site.volume * q.length_squared() / lambda
    }
}

/// The converged lattice gain of the potential induction ([`super::potential`]) for a
/// solenoidal vorticity mode of wavenumber `k` (rad/m): the curl of dv = curl psi, with
/// -lap psi = dOmega solved by Brookshaw's Laplacian, over dOmega,
///
///   g_P(k) = V^2 |Q(k)|^2 / lambda_B(k),   lambda_B(k) = sum_y c(y) (1 - cos k.y),
///
/// with Q(k) = sum_y gradW(y) sin(k . y) as for the Rankine sum (before the induction's scale).
/// 1.046 at long waves for the cubic spline at h = 4r, 0 at the lattice cut-off.
pub fn potential_gain(kernel: &CubicSpline, spacing: f64, k: DVec3) -> f64 {
    Brookshaw::new(kernel, spacing).gain(k)
}

/// The largest [`potential_gain`] over the Brillouin zone (1.045 at the default support): the
/// induction divides by it, so that its peak gain is beta^2.
pub fn potential_peak(kernel: &CubicSpline, spacing: f64) -> f64 {
    let b = Brookshaw::new(kernel, spacing);
    crate::primitives::lattice::largest_over_zone(spacing, |k| b.gain(k))
}

/// The diagonal of Brookshaw's Laplacian at a lattice site with its full support, sum_y c(y)
/// (1/m^2; 4.27 / d^2 at the default support).
pub fn potential_diagonal(kernel: &CubicSpline, spacing: f64) -> f64 {
    Brookshaw::new(kernel, spacing).c.iter().sum()
}

/// For every wavevector of the zone's grid ([`crate::primitives::lattice::largest_over_zone`]):
/// the potential induction's converged gain g_P(k) ([`potential_gain`]) and its sweep's ratio
/// lambda_B(k) / sum_y c(y), for the analysis of the induction's give-back every k-th step.
pub fn potential_modes(kernel: &CubicSpline, spacing: f64) -> Vec<(f64, f64)> {
    let b = Brookshaw::new(kernel, spacing);
    let diagonal: f64 = b.c.iter().sum();
    let mut modes = Vec::new();
    crate::primitives::lattice::largest_over_zone(spacing, |k| {
        modes.push((b.gain(k), b.symbol(k) / diagonal));
        0.0
    });
    modes
}

/// The largest lambda_B(k) / sum_y c(y) over the zone (1.36 at the default support): the relaxed
/// Jacobi sweep's factor 1 - w lambda_B / D stays in [0, 1) for a relaxation w up to 1 / that
/// ratio.
pub fn potential_sweep_ratio(kernel: &CubicSpline, spacing: f64) -> f64 {
    let b = Brookshaw::new(kernel, spacing);
    let diagonal: f64 = b.c.iter().sum();
    crate::primitives::lattice::largest_over_zone(spacing, |k| b.symbol(k) / diagonal)
}
