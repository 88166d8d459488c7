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
use crate::sim::view::{volumes, StateView};
use crate::sim::Neighborhood;
use crate::{Real, Vec3};
use rayon::prelude::*;

/// The artificial viscosity's sums of one step ([`Artificial::at`]), with kinematic viscosity
/// `nu` and boundary friction `nu_boundary` (m^2/s) for the support `h` (m).
pub struct Artificial<'a> {
    /// 2 (d + 2) nu (m^2/s).
    c: Real,
    /// 2 (d + 2) nu_b (m^2/s).
    cb: Real,
    /// 0.01 h^2 (m^2).
    eps: Real,
    /// The state it reads; its volumes may be empty when nu is 0.
    s: StateView<'a>,
}

impl<'a> Artificial<'a> {
    /// The sums over `state` (whose volumes are needed when `nu` is not 0).
    pub fn new(nu: Real, nu_boundary: Real, h: Real, state: StateView<'a>) -> Self {
        Self {
            c: 10.0 * nu,
            cb: 10.0 * nu_boundary,
            eps: 0.01 * h * h,
            s: state,
        }
    }

    /// Whether the fluid term needs the volumes ([`volumes`]).
    pub fn needs_volume(nu: Real) -> bool {
        nu != 0.0
    }

    /// Whether the fluid pairs add anything (nu is not 0).
    #[inline]
    pub fn has_fluid_term(&self) -> bool {
        self.c != 0.0
    }

    /// Whether the boundary pairs add anything (nu_b is not 0).
    #[inline]
    pub fn has_boundary_term(&self) -> bool {
        self.cb != 0.0
    }

    /// The fluid pair (i, j)'s term 2 (d + 2) nu (m_j/rho_j) (v_ij . x_ij) / (|x_ij|^2 + 0.01 h^2)
    /// gradW_ij (m/s^2) for particle i at `xi`, with v_ij = `vij` and gradW_ij = `g`.
    #[inline]
    pub fn fluid_pair(&self, xi: Vec3, j: usize, vij: Vec3, g: Vec3) -> Vec3 {
        let xij = xi - self.s.x[j];
        g * (self.c * self.s.volume[j] * vij.dot(xij) / (xij.length_squared() + self.eps))
    }

    /// The boundary pair (i, b)'s friction term 2 (d + 2) nu_b (Psi_b/rho_i) (v_ib . x_ib) /
    /// (|x_ib|^2 + 0.01 h^2) gradW_ib (m/s^2) for particle i at `xi` with velocity `vi`.
    #[inline]
    pub fn boundary_pair(&self, i: usize, xi: Vec3, vi: Vec3, b: usize, g: Vec3) -> Vec3 {
        let bnd = self.s.bnd;
        let xib = xi - bnd.x[b];
        let vib = vi - bnd.v[b];
        g * (self.cb * (bnd.psi[b] / self.s.rho[i]) * vib.dot(xib)
            / (xib.length_squared() + self.eps))
    }

    /// Particle i's viscous acceleration (m/s^2) and, with `want_curl`, its SPH vorticity
    /// omega_i = (m/rho_i) sum_j (v_i - v_j) x gradW_ij over fluid neighbours (1/s; zero
    /// without).
    #[inline]
    pub fn at(&self, i: usize, want_curl: bool) -> (Vec3, Vec3) {
        let (fluid, boundary) = (self.has_fluid_term(), self.has_boundary_term());
        let (mut sum, mut rot) = (Vec3::ZERO, Vec3::ZERO);
        let (xi, vi, v) = (self.s.x[i], self.s.v[i], self.s.v);
        if fluid || want_curl {
            for (j, g) in self.s.nb.fluid.pairs_of(i) {
                let vij = vi - v[j];
                if want_curl {
                    rot += vij.cross(g);
                }
                if fluid {
                    sum += self.fluid_pair(xi, j, vij, g);
                }
            }
        }
        if boundary {
            for (b, g) in self.s.nb.boundary.pairs_of(i) {
                sum += self.boundary_pair(i, xi, vi, b, g);
            }
        }
        (sum, rot * (self.s.mass / self.s.rho[i]))
    }
}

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
    let volume = if Artificial::needs_volume(nu) {
        volumes(mass, rho)
    } else {
        Vec::new()
    };
    let state = StateView {
        mass,
        x,
        v,
        rho,
        volume: &volume,
        nb,
        bnd,
    };
    let pass = Artificial::new(nu, nu_boundary, h, state);
    match curl {
        Some(curl) => acc
            .par_iter_mut()
            .zip(curl.par_iter_mut())
            .enumerate()
            .with_min_len(256)
            .for_each(|(i, (a, w))| {
                let (sum, rot) = pass.at(i, true);
                *a += sum;
                *w = rot;
            }),
        None => acc
            .par_iter_mut()
            .enumerate()
            .with_min_len(256)
            .for_each(|(i, a)| *a += pass.at(i, false).0),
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
