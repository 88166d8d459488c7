//! Viscosity.
//!
//! * Artificial viscosity (Monaghan 2005, Sect. 5.5) in its Laplacian form, the "standard"
//!   viscosity of SPlisHSPlasH, with kinematic viscosity nu (m^2/s), d = 3:
//!
//!   ```text
//!   a_i = 2 (d + 2) nu sum_j (m_j/rho_j) (v_ij . x_ij) / (|x_ij|^2 + 0.01 h^2) gradW_ij
//!       + 2 (d + 2) nu_b sum_b (Psi_b/rho_i) (v_ib . x_ib) / (|x_ib|^2 + 0.01 h^2) gradW_ib
//!   ```
//!
//!   the second line being friction against solids (nu_b = 0: free slip).
//! * XSPH velocity smoothing (Monaghan 1989): v_i <- v_i + eps sum_j (m_j/rho_j) (v_j - v_i) W_ij.

use crate::sim::solids::boundary::BoundaryModel;
use crate::sim::Neighborhood;
use crate::{Real, Vec3};
use rayon::prelude::*;

/// Artificial-viscosity acceleration of every fluid particle (m/s^2), added to `acc`. With
/// `curl`, the same pass also writes the SPH vorticity of `v`, Eq. (6) of Wang et al. 2020,
/// omega_i = (m/rho_i) sum_j (v_i - v_j) x gradW_ij over fluid neighbours (1/s): it visits the
/// same pairs, so the Rankine refinement's refined vorticity costs no pass of its own.
#[allow(clippy::too_many_arguments)]
pub fn artificial(
    nu: Real,
    nu_boundary: Real,
    h: Real,
    mass: Real,
    x: &[Vec3],
    v: &[Vec3],
    rho: &[Real],
    nb: &Neighborhood,
    bnd: &BoundaryModel,
    acc: &mut [Vec3],
    curl: Option<&mut [Vec3]>,
) {
    let eps = 0.01 * h * h;
    let c = 10.0 * nu;
    // The neighbours' volumes m/rho_j (m^3), one division per particle instead of one per pair
    // (the same quotient, so the same bits): each pair's terms waited on two divisions in a
    // row, and with one the pass takes 8 % less (advection stage, reference dam break).
    let volume: Vec<Real> = if c != 0.0 {
        rho.par_iter().map(|&r| mass / r).collect()
    } else {
        Vec::new()
    };
    let cb = 10.0 * nu_boundary;
    // The viscous sum (and, with `want_curl`, the curl sum) of particle i.
    let sums = |i: usize, want_curl: bool| {
        let (mut sum, mut rot) = (Vec3::ZERO, Vec3::ZERO);
        let (xi, vi) = (x[i], v[i]);
        if c != 0.0 || want_curl {
            for (j, g) in nb.fluid.pairs_of(i) {
                let vij = vi - v[j];
                if want_curl {
                    rot += vij.cross(g);
                }
                if c != 0.0 {
                    let xij = xi - x[j];
                    sum += g * (c * volume[j] * vij.dot(xij) / (xij.length_squared() + eps));
                }
            }
        }
        if cb != 0.0 {
            for (b, g) in nb.boundary.pairs_of(i) {
                let xib = xi - bnd.x[b];
                let vib = vi - bnd.v[b];
                sum +=
                    g * (cb * (bnd.psi[b] / rho[i]) * vib.dot(xib) / (xib.length_squared() + eps));
            }
        }
        (sum, rot * (mass / rho[i]))
    };
    match curl {
        Some(curl) => acc
            .par_iter_mut()
            .zip(curl.par_iter_mut())
            .enumerate()
            .with_min_len(256)
            .for_each(|(i, (a, w))| {
                let (sum, rot) = sums(i, true);
                *a += sum;
                *w = rot;
            }),
        None => acc
            .par_iter_mut()
            .enumerate()
            .with_min_len(256)
            .for_each(|(i, a)| *a += sums(i, false).0),
    }
}

/// XSPH-smoothed velocities with coefficient `eps` (dimensionless). The fluid list must carry
/// the kernel values ([`crate::primitives::neighbors::NeighborList::w`]).
pub fn xsph(eps: Real, mass: Real, v: &[Vec3], rho: &[Real], nb: &Neighborhood) -> Vec<Vec3> {
    assert_eq!(
        nb.fluid.w.len(),
        nb.fluid.pairs(),
        "XSPH needs the fluid list built with kernel values (neighbors::rebuild with kernel_values)"
    );
    (0..v.len())
        .into_par_iter()
        .with_min_len(256)
        .map(|i| {
            let (mut sum, vi) = (Vec3::ZERO, v[i]);
            let r = nb.fluid.range(i);
            for (&j, &w_ij) in nb.fluid.index[r.clone()].iter().zip(&nb.fluid.w[r]) {
                let j = j as usize;
                sum += (v[j] - vi) * ((mass / rho[j]) * w_ij);
            }
            vi + sum * eps
        })
        .collect()
}
