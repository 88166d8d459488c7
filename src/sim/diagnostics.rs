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

/// The fluid's kinetic energy followed through the stages of a step: each stage's work is the
/// energy after it minus the energy before it (J). Every sum is the deterministic chunked one
/// of [`kinetic_energy`], so the works are the same at any thread count.
#[derive(Clone, Copy, Debug)]
pub struct EnergyTrace {
    mass: Real,
    last: f64,
}

impl EnergyTrace {
    /// Starts at the velocities `v` (m/s) of particles of mass `mass` (kg).
    pub fn new(mass: Real, v: &[Vec3]) -> Self {
        Self {
            mass,
            last: kinetic_energy(v, mass),
        }
    }

    /// The work (J) of the stage that produced `v`, when the stage `ran`; 0 otherwise (its
    /// velocities are unchanged, so no sum is needed).
    pub fn next_if(&mut self, ran: bool, v: &[Vec3]) -> f64 {
        if !ran {
            return 0.0;
        }
        let now = kinetic_energy(v, self.mass);
        let work = now - self.last;
        self.last = now;
        work
    }
}

/// Largest speed |v_i| (m/s).
pub fn max_speed(v: &[Vec3]) -> f64 {
    reduce::max(v.len(), |i| v[i].length() as f64)
}

/// Energies and vorticity statistics of a frame (written to `stats.csv`).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct FrameEnergy {
    /// Rotational kinetic energy sum_i 1/2 I |Omega_i|^2 with I = m (2r)^2 / 6, the particle's
    /// cube of side 2r spinning at its angular velocity Omega: the micropolar angular velocity
    /// under that model, otherwise the fluid's own, Omega = omega / 2 (J).
    pub rotational: f64,
    /// Whether `rotational` is a degree of freedom of its own (micropolar SPH's particle spin)
    /// and so part of the total energy; otherwise it is the share of the linear kinetic energy
    /// that turns with the fluid, already counted there.
    pub independent_spin: bool,
    /// Potential energy sum_i -m g . x_i (J), zero at the world origin.
    pub potential: f64,
    /// Mean vorticity magnitude |omega| (1/s).
    pub vorticity_mean: f64,
    /// 99th percentile of |omega| (1/s): the magnitude below which 99 % of the particles lie.
    pub vorticity_p99: f64,
}

impl FrameEnergy {
    /// Total energy (J) for the linear kinetic energy `kinetic` (J): kinetic + potential, plus
    /// the rotational energy where it is an independent degree of freedom.
    pub fn total(&self, kinetic: f64) -> f64 {
        let spin = if self.independent_spin {
            self.rotational
        } else {
            0.0
        };
        kinetic + self.potential + spin
    }
}

/// The energies and vorticity statistics of particles at `x` (m) with vorticity `omega` (1/s),
/// angular velocity `spin` (rad/s; None: omega / 2), mass `mass` (kg), radius `r` (m), in
/// gravity `g` (m/s^2). Deterministic.
pub fn frame_energy(
    x: &[Vec3],
    omega: &[Vec3],
    spin: Option<&[Vec3]>,
    mass: Real,
    r: f64,
    g: Vec3,
) -> FrameEnergy {
    let n = x.len();
    if n == 0 {
        return FrameEnergy::default();
    }
    let m = mass as f64;
    let inertia = m * (2.0 * r) * (2.0 * r) / 6.0;
    let rotational = 0.5
        * inertia
        * match spin {
            Some(w) => reduce::sum(n, |i| w[i].length_squared() as f64),
            None => 0.25 * reduce::sum(n, |i| omega[i].length_squared() as f64),
        };
    let potential = -m * reduce::sum(n, |i| g.dot(x[i]) as f64);
    let mut mags: Vec<f64> = omega.iter().map(|w| w.length() as f64).collect();
    let vorticity_mean = reduce::sum(n, |i| mags[i]) / n as f64;
    mags.sort_by(f64::total_cmp);
    let p99 = mags[((0.99 * n as f64).ceil() as usize).clamp(1, n) - 1];
    FrameEnergy {
        rotational,
        independent_spin: spin.is_some(),
        potential,
        vorticity_mean,
        vorticity_p99: p99,
    }
}
