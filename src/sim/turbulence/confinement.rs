//! Vorticity confinement in the form of Macklin & Mueller 2013 (Position Based Fluids, Sect. 5),
//! with the sign that strengthens vortices:
//!
//!   eta_i = sum_j (m_j / rho_j) |omega_j| gradW_ij       (1/m, gradient of |omega|)
//!   N_i   = eta_i / |eta_i|
//!   a_i   = epsilon (N_i x omega_i)                       (m/s^2, epsilon in m/s)
//!
//! N points towards stronger vorticity, so N x omega turns with the flow around a vortex core
//! and spins it up. (SPlisHSPlasH's VorticityConfinement has the opposite sign and slows
//! vortices.) The model adds energy by design; it does not conserve it.

use crate::sim::Neighborhood;
use crate::{Real, Vec3};
use rayon::prelude::*;

/// Adds the confinement acceleration (m/s^2) for coefficient `epsilon` (m/s) to `acc`, from the
/// vorticity `omega` (1/s) of the current state.
pub fn accelerate(
    epsilon: Real,
    mass: Real,
    omega: &[Vec3],
    rho: &[Real],
    nb: &Neighborhood,
    acc: &mut [Vec3],
) {
    // The neighbours' weights (m_j/rho_j) |omega_j| (m^3/s), once per particle instead of once
    // per pair: the same operations on the same values, so the same bits, and the pair loop
    // keeps no square root or division.
    let weight: Vec<Real> = omega
        .par_iter()
        .zip(rho)
        .map(|(w, &r)| (mass / r) * w.length())
        .collect();
    acc.par_iter_mut()
        .enumerate()
        .with_min_len(256)
        .for_each(|(i, a)| {
            let mut eta = Vec3::ZERO;
            for (j, g) in nb.fluid.pairs_of(i) {
                eta += g * weight[j];
            }
            let len = eta.length();
            if len > 1e-12 {
                *a += (eta / len).cross(omega[i]) * epsilon;
            }
        });
}
