//! Diagnostics of a particle state: density error, kinetic energy, speed. Every sum goes through
//! the deterministic reductions of [`crate::sim::reduce`].

use crate::sim::reduce;
use crate::{Real, Vec3};

/// Measured compression of the fluid: the average over all particles of
/// max(0, rho_i - rho0)/rho0 and the maximum of (rho_i - rho0)/rho0 (fractions of rho0; 0.001 =
/// 0.1 %). Free-surface particles, which lack neighbours, count as uncompressed.
pub fn density_error(rho: &[Real], rho0: Real) -> (f64, f64) {
    let r0 = rho0 as f64;
    let n = rho.len();
    let (sum, max) = reduce::sum_max(n, |i| ((rho[i] as f64 - r0) / r0).max(0.0));
    (if n > 0 { sum / n as f64 } else { 0.0 }, max)
}

/// Kinetic energy sum_i 1/2 m |v_i|^2 (J).
pub fn kinetic_energy(v: &[Vec3], mass: Real) -> f64 {
    0.5 * mass as f64 * reduce::sum(v.len(), |i| v[i].length_squared() as f64)
}

/// Largest speed |v_i| (m/s).
pub fn max_speed(v: &[Vec3]) -> f64 {
    reduce::max(v.len(), |i| v[i].length() as f64)
}
