//! Turbulence models that act on the velocity before advection (Algorithm 1, lines 1-6).

pub mod confinement;
pub mod micropolar;
pub mod rankine;

use crate::sim::Neighborhood;
use crate::{Real, Vec3};
use rayon::prelude::*;

/// Vorticity omega_i = curl v_i (1/s), Eq. (6) of Wang et al. 2020:
///
///   omega_i = (1/rho_i) sum_j m_j (v_i - v_j) x gradW_ij
///
/// over **fluid** neighbours only: boundary particles carry no vorticity (Sect. 4.3).
pub fn vorticity(mass: Real, v: &[Vec3], rho: &[Real], nb: &Neighborhood, out: &mut Vec<Vec3>) {
    out.resize(v.len(), Vec3::ZERO);
    out.par_iter_mut()
        .enumerate()
        .with_min_len(256)
        .for_each(|(i, w)| {
            let (mut sum, vi) = (Vec3::ZERO, v[i]);
            for (j, g) in nb.fluid.pairs_of(i) {
                sum += (vi - v[j]).cross(g);
            }
            *w = sum * (mass / rho[i]);
        });
}
