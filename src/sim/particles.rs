//! Structure-of-arrays storage of the fluid particles' persistent state.
//!
//! Only what must survive from one step to the next lives here (and in the resume checkpoint);
//! per-step temporaries belong to the stage that computes them.

use crate::primitives::neighbors::permute;
use crate::{Real, Vec3};

/// Persistent per-particle fluid state, one `Vec` per field.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Fluid {
    /// Positions x (m).
    pub x: Vec<Vec3>,
    /// Velocities v (m/s).
    pub v: Vec<Vec3>,
    /// Pressure p of the last step (Pa), the IISPH warm start.
    pub p: Vec<Real>,
    /// Refined vorticity of the previous step, omega~^{n-1} = omega^{n-1} + curl(dv^{n-1}) (1/s),
    /// for the Rankine refinement.
    pub omega_prev: Vec<Vec3>,
    /// Angular velocity w of each particle (rad/s), the micropolar model's own state; zero
    /// under the other models.
    pub spin: Vec<Vec3>,
    /// Vector potential psi of the Rankine refinement's potential induction (m^2/s): the
    /// solution of -lap psi = dOmega that one relaxed Jacobi sweep per step carries forward
    /// ([`crate::sim::turbulence::rankine::potential`]); zero under every other setting.
    pub psi: Vec<Vec3>,
    /// What the Rankine refinement has to give back on its next give-back step, with
    /// `turbulence.interval` k > 1: under the Rankine sum the vorticity measured as dissipated
    /// since it last gave any back, summed over those steps (1/s;
    /// [`crate::sim::turbulence::rankine::Rankine::refine`]); under the potential induction the
    /// potentials psi those steps started from, summed (m^2/s), whose curl the give-back adds
    /// ([`crate::sim::turbulence::rankine::potential`]). Zero under every other setting.
    pub pending: Vec<Vec3>,
    /// Stable identity of each particle: assigned once, in seeding and emission order, and
    /// carried through every sort and removal (the frame PLY's `id`; the whitewater stage
    /// seeds its random numbers with it).
    pub id: Vec<u32>,
    /// The id the next pushed particle gets.
    pub next_id: u32,
}

impl Fluid {
    /// Number of particles.
    pub fn len(&self) -> usize {
        self.x.len()
    }

    /// True when no particle is left.
    pub fn is_empty(&self) -> bool {
        self.x.is_empty()
    }

    /// Appends a particle at rest pressure and zero vorticity history, with the next id.
    pub fn push(&mut self, x: Vec3, v: Vec3) {
        self.id.push(self.next_id);
        self.next_id = self.next_id.wrapping_add(1);
        self.x.push(x);
        self.v.push(v);
        self.p.push(0.0);
        self.omega_prev.push(Vec3::ZERO);
        self.spin.push(Vec3::ZERO);
        self.psi.push(Vec3::ZERO);
        self.pending.push(Vec3::ZERO);
    }

    /// Reorders every field: particle `k` becomes old particle `perm[k]`.
    pub fn permute(&mut self, perm: &[u32]) {
        self.x = permute(&self.x, perm);
        self.v = permute(&self.v, perm);
        self.p = permute(&self.p, perm);
        self.omega_prev = permute(&self.omega_prev, perm);
        self.spin = permute(&self.spin, perm);
        self.psi = permute(&self.psi, perm);
        self.pending = permute(&self.pending, perm);
        self.id = permute(&self.id, perm);
    }

    /// Keeps the particles for which `keep[i]` is true, in order. Returns how many were removed.
    pub fn retain(&mut self, keep: &[bool]) -> usize {
        let before = self.len();
        let perm: Vec<u32> = (0..before as u32).filter(|&i| keep[i as usize]).collect();
        if perm.len() != before {
            self.permute(&perm);
        }
        before - perm.len()
    }
}
