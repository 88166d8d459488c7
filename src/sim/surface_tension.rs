//! Surface tension: cohesion and curvature forces of Akinci, Akinci and Teschner 2013
//! ("Versatile surface tension and adhesion for SPH fluids"), between fluid particles:
//!
//!   n_i = h sum_j (m_j / rho_j) gradW_ij                       (Eq. 6, dimensionless)
//!   a_i = -gamma sum_j K_ij [ m_j C(|x_ij|) x_ij / |x_ij| + (n_i - n_j) ]   (Eqs. 1, 5, 7)
//!   K_ij = 2 rho0 / (rho_i + rho_j)
//!   C(r) = 32 / (pi h^9) * { (h - r)^3 r^3            for h/2 < r <= h
//!                           { 2 (h - r)^3 r^3 - h^6/64  for 0 < r <= h/2     (Eq. 2)
//!
//! with h the kernel support (m) and gamma the coefficient of the paper (the same number in
//! both terms, as in the paper and in SPlisHSPlasH; water at centimetre resolution looks right
//! around 0.1 to 1). Adhesion to solids is not modelled.

use crate::sim::Neighborhood;
use crate::{Real, Vec3};
use rayon::prelude::*;

/// Akinci 2013 cohesion spline C(r) (1/m^3) for support `h` (m).
pub fn cohesion_spline(r: Real, h: Real) -> Real {
    if r <= 0.0 || r > h {
        return 0.0;
    }
    let k = 32.0 / (std::f64::consts::PI as Real * h.powi(9));
    let a = (h - r).powi(3) * r.powi(3);
    if 2.0 * r > h {
        k * a
    } else {
        k * (2.0 * a - h.powi(6) / 64.0)
    }
}

/// Adds the surface-tension acceleration (m/s^2) of every fluid particle to `acc`.
#[allow(clippy::too_many_arguments)]
pub fn akinci(
    gamma: Real,
    h: Real,
    rho0: Real,
    mass: Real,
    x: &[Vec3],
    rho: &[Real],
    nb: &Neighborhood,
    acc: &mut [Vec3],
) {
    let normals: Vec<Vec3> = (0..x.len())
        .into_par_iter()
        .with_min_len(256)
        .map(|i| {
            let mut n = Vec3::ZERO;
            for (j, g) in nb.fluid.pairs_of(i) {
                n += g * (mass / rho[j]);
            }
            n * h
        })
        .collect();
    acc.par_iter_mut()
        .enumerate()
        .with_min_len(256)
        .for_each(|(i, a)| {
            let mut sum = Vec3::ZERO;
            for &j in nb.fluid.of(i) {
                let j = j as usize;
                let xij = x[i] - x[j];
                let r = xij.length();
                if r <= 1e-9 * h {
                    continue;
                }
                let k_ij = 2.0 * rho0 / (rho[i] + rho[j]);
                let cohesion = xij * (mass * cohesion_spline(r, h) / r);
                sum += (cohesion + (normals[i] - normals[j])) * k_ij;
            }
            *a -= sum * gamma;
        });
}
