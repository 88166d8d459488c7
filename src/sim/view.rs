//! What the force passes of a step read: the fluid's state at the step's start, its neighbour
//! lists and the boundary, as one plain value that the passes share.

use crate::sim::solids::boundary::BoundaryModel;
use crate::sim::Neighborhood;
use crate::{Real, Vec3};
use rayon::prelude::*;

/// The fluid's state at the start of a step, read by the pair passes of line 8 (viscosity,
/// micropolar SPH).
#[derive(Clone, Copy)]
pub struct StateView<'a> {
    /// Particle mass m (kg).
    pub mass: Real,
    /// Positions (m).
    pub x: &'a [Vec3],
    /// Velocities (m/s).
    pub v: &'a [Vec3],
    /// Densities rho (kg/m^3).
    pub rho: &'a [Real],
    /// Volumes m/rho per particle (m^3; [`volumes`]); may be empty when no pass reads them.
    pub volume: &'a [Real],
    /// Fluid and boundary neighbour lists of the positions.
    pub nb: &'a Neighborhood,
    /// The boundary particles (Akinci 2012).
    pub bnd: &'a BoundaryModel,
}

/// The neighbours' volumes m/rho_j (m^3) of the pair passes: one division per particle instead
/// of one per pair (the same quotient, so the same bits). Each pair's terms waited on two
/// divisions in a row, and with one the viscosity pass takes 8 % less (advection stage,
/// reference dam break).
pub fn volumes(mass: Real, rho: &[Real]) -> Vec<Real> {
    rho.par_iter().map(|&r| mass / r).collect()
}
