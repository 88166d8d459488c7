//! Free rigid solids, two-way coupled with the fluid (Akinci et al. 2012, Sect. 4.3).
//!
//! The fluid pushes a free solid through its boundary particles: fluid particle i and boundary
//! particle b exchange the pressure force
//!
//!   F_{b<-i} = m_i Psi_b (p_i / rho_i^2) gradW_ib      (N; the reaction of the fluid's
//!                                                       boundary pressure acceleration)
//!
//! summed into a force F and a torque T = sum (x_b - c) x F_b about the centre of mass c. The
//! solid then moves by symplectic Euler: v += dt (F / M + g), w += dt I^-1 (T - w x I w),
//! c += dt v, q += dt/2 [w, 0] q. Contacts with static and scripted solids are resolved with
//! sequential impulses (no restitution, Coulomb friction) and a position correction. Free
//! solids do not collide with each other in this version.

use crate::sim::geometry::Shape;
use crate::sim::reduce::CHUNK;
use crate::Vec3;
use glam::{DMat3, DQuat, DVec3};
use rayon::prelude::*;

/// Coulomb friction coefficient of solid contacts.
const FRICTION: f64 = 0.5;
/// Sequential-impulse sweeps over the contacts per step.
const CONTACT_SWEEPS: usize = 10;

/// Mass properties of a free solid.
#[derive(Clone, Debug)]
pub struct RigidBody {
    /// Mass (kg).
    pub mass: f64,
    /// Inertia tensor about the centre of mass, rest orientation (kg m^2).
    pub inertia: DMat3,
    /// Centre of mass at rest (m).
    pub center: DVec3,
}

/// The moving state of a free solid (kept in the checkpoint).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RigidState {
    /// Centre of mass (m).
    pub x: DVec3,
    /// Orientation relative to rest.
    pub q: DQuat,
    /// Linear velocity (m/s).
    pub v: DVec3,
    /// Angular velocity (rad/s, world axes).
    pub w: DVec3,
}

impl RigidBody {
    /// Mass properties of `shape` at `density` (kg/m^3), by summing the cells of a lattice of
    /// spacing `cell` (m) whose centres lie inside the solid. `None` when it holds no cell.
    pub fn new(shape: &Shape, density: f64, cell: f64) -> Option<Self> {
        let (lo, hi) = shape.bounds();
        let n = ((hi - lo) / cell).ceil().as_uvec3();
        let inside: Vec<DVec3> = (0..n.z)
            .into_par_iter()
            .flat_map_iter(|k| {
                (0..n.y).flat_map(move |j| {
                    (0..n.x).filter_map(move |i| {
                        let p = lo + (DVec3::new(i as f64, j as f64, k as f64) + 0.5) * cell;
                        (shape.fluid_distance(p) < 0.0).then_some(p)
                    })
                })
            })
            .collect();
        if inside.is_empty() {
            return None;
        }
        let dm = density * cell * cell * cell;
        let mass = dm * inside.len() as f64;
        let center = inside.iter().sum::<DVec3>() / inside.len() as f64;
        let mut inertia = DMat3::ZERO;
        for p in &inside {
            let r = *p - center;
            inertia += (DMat3::IDENTITY * r.length_squared()
                - DMat3::from_cols(r * r.x, r * r.y, r * r.z))
                * dm;
        }
        // A single cell's own inertia (side `cell`), so that thin solids are not singular.
        inertia += DMat3::IDENTITY * (mass * cell * cell / 6.0);
        Some(Self {
            mass,
            inertia,
            center,
        })
    }

    /// The state at rest.
    pub fn rest(&self) -> RigidState {
        RigidState {
            x: self.center,
            q: DQuat::IDENTITY,
            v: DVec3::ZERO,
            w: DVec3::ZERO,
        }
    }

    /// Inverse world inertia tensor in orientation `q` (1/(kg m^2)).
    pub fn inverse_inertia(&self, q: DQuat) -> DMat3 {
        let r = DMat3::from_quat(q);
        r * self.inertia.inverse() * r.transpose()
    }

    /// Advances the velocities over `dt` (s) under force `f` (N), torque `t` (N m) and
    /// gravity `g` (m/s^2).
    pub fn accelerate(&self, s: &mut RigidState, f: DVec3, t: DVec3, g: DVec3, dt: f64) {
        s.v += (f / self.mass + g) * dt;
        let r = DMat3::from_quat(s.q);
        let i_world = r * self.inertia * r.transpose();
        s.w += self.inverse_inertia(s.q) * (t - s.w.cross(i_world * s.w)) * dt;
    }

    /// Removes the approach velocity at the contacts `(point, normal into the fluid, velocity
    /// of the other solid)` by sequential impulses with Coulomb friction.
    pub fn resolve_contacts(&self, s: &mut RigidState, contacts: &[(DVec3, DVec3, DVec3)]) {
        let inv_i = self.inverse_inertia(s.q);
        for _ in 0..CONTACT_SWEEPS {
            for &(p, n, other) in contacts {
                let r = p - s.x;
                let rel = s.v + s.w.cross(r) - other;
                let vn = rel.dot(n);
                if vn >= 0.0 {
                    continue;
                }
                let k = 1.0 / self.mass + n.dot((inv_i * r.cross(n)).cross(r));
                let jn = -vn / k;
                let vt = rel - n * vn;
                let jt = if vt.length() > 1e-12 {
                    let t = vt.normalize();
                    let kt = 1.0 / self.mass + t.dot((inv_i * r.cross(t)).cross(r));
                    -t * (vt.length() / kt).min(FRICTION * jn)
                } else {
                    DVec3::ZERO
                };
                let j = n * jn + jt;
                s.v += j / self.mass;
                s.w += inv_i * r.cross(j);
            }
        }
    }

    /// Advances the pose over `dt` (s).
    pub fn drift(s: &mut RigidState, dt: f64) {
        s.x += s.v * dt;
        let w = DQuat::from_xyzw(s.w.x, s.w.y, s.w.z, 0.0);
        s.q = (s.q + w * s.q * (0.5 * dt)).normalize();
    }
}

/// Pressure force and torque (about each body's centre `centers[k]`) that the fluid exerts on
/// the boundary particles of every free solid, F_{b<-i} = m_i Psi_b (p_i / rho_i^2) gradW_ib.
/// `free[body]` maps a boundary particle's body to its free-solid slot. Summed in fixed chunks
/// of fluid particles in order, so the result does not depend on the thread count.
#[allow(clippy::too_many_arguments)]
pub fn fluid_forces(
    free: &[Option<usize>],
    centers: &[DVec3],
    mass: f64,
    p: &[crate::Real],
    rho: &[crate::Real],
    offsets: &[u32],
    index: &[u32],
    grad: &[Vec3],
    bx: &[Vec3],
    psi: &[crate::Real],
    body: &[u32],
) -> Vec<(DVec3, DVec3)> {
    let n = p.len();
    let slots = centers.len();
    let partials: Vec<Vec<(DVec3, DVec3)>> = (0..n.div_ceil(CHUNK))
        .into_par_iter()
        .map(|c| {
            let mut acc = vec![(DVec3::ZERO, DVec3::ZERO); slots];
            for i in c * CHUNK..((c + 1) * CHUNK).min(n) {
                let pi = p[i] as f64 / (rho[i] as f64 * rho[i] as f64);
                if pi == 0.0 {
                    continue;
                }
                for k in offsets[i] as usize..offsets[i + 1] as usize {
                    let b = index[k] as usize;
                    let Some(slot) = free[body[b] as usize] else {
                        continue;
                    };
                    let g = grad[k];
                    let f = DVec3::new(g.x as f64, g.y as f64, g.z as f64)
                        * (mass * psi[b] as f64 * pi);
                    let xb = DVec3::new(bx[b].x as f64, bx[b].y as f64, bx[b].z as f64);
                    acc[slot].0 += f;
                    acc[slot].1 += (xb - centers[slot]).cross(f);
                }
            }
            acc
        })
        .collect();
    let mut total = vec![(DVec3::ZERO, DVec3::ZERO); slots];
    for part in partials {
        for (t, q) in total.iter_mut().zip(part) {
            t.0 += q.0;
            t.1 += q.1;
        }
    }
    total
}
