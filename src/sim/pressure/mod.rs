//! Pressure solvers: they turn the advected velocity into a pressure acceleration that makes the
//! predicted density match the rest density.

pub mod dfsph;
pub mod iisph;

use crate::sim::reduce;
use crate::Real;

/// Whether the seeded fluid fills its container: no particle of the initial densities `rho`
/// (kg/m^3) lies more than `max_deficit` (a fraction) below `rho0`. The world passes half the
/// deficit of a particle on a flat free surface for its kernel (`boundary::free_surface_deficit`,
/// 15 % at the default support of 4 r): any free surface as large as the kernel leaves some
/// particle at least that short, and only voids of a few missing particles show less, too small
/// to hold the volume the mean bias stands for. The world decides once, from the scene's
/// seeding and only for scenes that cannot add or remove fluid or change the container (no
/// emitters, sinks, moving or free solids), so that a step never switches between the two
/// targets of [`target_density`].
pub fn fills_container(rho: &[Real], rho0: Real, max_deficit: f64) -> bool {
    let r0 = rho0 as f64;
    !rho.is_empty() && reduce::max(rho.len(), |i| 1.0 - rho[i] as f64 / r0) <= max_deficit
}

/// The density the pressure solve drives every particle to (kg/m^3): rho0, or for a fluid
/// `sealed` in its container the mean of the densities `rho` when it exceeds rho0.
///
/// In a sealed container the fluid's volume is fixed, so the solver can move particles but
/// cannot change their mean density. The SPH density of a disordered arrangement is higher than
/// that of the lattice it was seeded on (at the default support, relative displacements of
/// 3 % of the spacing already raise the kernel sum by 0.1 %, the default tolerance: the lattice
/// sum of the kernel's Laplacian is 2.8 times its sum, per square spacing), and the mean of that
/// bias cannot be removed. It is the compatibility condition of the pressure Poisson problem
/// with walls all round: the mean of its source must vanish. A solver that still drives the
/// mean to rho0 presses the whole fluid at its tolerance in every step and rarefies the layers
/// along the walls, where the clamped pressure cannot hold them. In the Taylor-Green box
/// (`scenes/taylor_green.toml`) that broke the vortex into particle noise (docs/study.md).
/// A fluid with a free surface can expand, and keeps rho0. The densities of a sealed fluid,
/// and with them the impact guard's measured compression (`solver.max_compression`), still
/// report that bias against rho0.
pub fn target_density(rho: &[Real], rho0: Real, sealed: bool) -> Real {
    if !sealed || rho.is_empty() {
        return rho0;
    }
    let mean = reduce::sum(rho.len(), |i| rho[i] as f64) / rho.len() as f64;
    if mean > rho0 as f64 {
        mean as Real
    } else {
        rho0
    }
}

/// What one pressure solve did.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct SolveStats {
    /// Jacobi iterations performed.
    pub iterations: u32,
    /// Final predicted average compression (fraction of rho0).
    pub avg_error: f64,
    /// Final predicted maximum compression (fraction of rho0).
    pub max_error: f64,
}
