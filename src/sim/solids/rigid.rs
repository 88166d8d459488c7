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
//! c += dt v, q += dt/2 [w, 0] q. Contacts with the other solids are resolved with sequential
//! impulses (no restitution, Coulomb friction), equal and opposite between two free solids, and
//! a position correction.

use crate::primitives::neighbors::NeighborList;
use crate::sim::reduce::CHUNK;
use crate::sim::solids::geometry::Shape;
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

    /// Advances the pose over `dt` (s).
    pub fn drift(s: &mut RigidState, dt: f64) {
        s.x += s.v * dt;
        let w = DQuat::from_xyzw(s.w.x, s.w.y, s.w.z, 0.0);
        s.q = (s.q + w * s.q * (0.5 * dt)).normalize();
    }
}

/// A contact of free solid `a` (slot) with another solid at point `p` (m), normal `n` pointing
/// from the other solid to `a`.
#[derive(Clone, Copy, Debug)]
pub struct Contact {
    /// Free-solid slot that owns the contact point.
    pub a: usize,
    /// The other solid's free slot, or `None` for a static or scripted solid.
    pub b: Option<usize>,
    /// Contact point (m).
    pub p: DVec3,
    /// Unit normal out of the other solid (towards `a`).
    pub n: DVec3,
    /// Velocity of a static or scripted other solid at `p` (m/s).
    pub v_other: DVec3,
    /// Overlap depth (m); negative within the contact slop.
    pub depth: f64,
}

/// Sequential impulses over all contacts of all free solids: each contact's approach velocity
/// is removed (no restitution) with Coulomb friction; between two free solids the impulse is
/// equal and opposite.
pub fn solve_contacts(bodies: &[&RigidBody], states: &mut [RigidState], contacts: &[Contact]) {
    let inv_i: Vec<DMat3> = bodies
        .iter()
        .zip(states.iter())
        .map(|(b, s)| b.inverse_inertia(s.q))
        .collect();
    let point_velocity = |s: &RigidState, p: DVec3| s.v + s.w.cross(p - s.x);
    let response = |k: usize, s: &RigidState, p: DVec3, d: DVec3| {
        let r = p - s.x;
        1.0 / bodies[k].mass + d.dot((inv_i[k] * r.cross(d)).cross(r))
    };
    for _ in 0..CONTACT_SWEEPS {
        for c in contacts {
            let other = match c.b {
                Some(j) => point_velocity(&states[j], c.p),
                None => c.v_other,
            };
            let rel = point_velocity(&states[c.a], c.p) - other;
            let vn = rel.dot(c.n);
            if vn >= 0.0 {
                continue;
            }
            let mass_n = |d: DVec3| {
                response(c.a, &states[c.a], c.p, d)
                    + c.b.map_or(0.0, |j| response(j, &states[j], c.p, d))
            };
            let jn = -vn / mass_n(c.n);
            let vt = rel - c.n * vn;
            let jt = if vt.length() > 1e-12 {
                let t = vt.normalize();
                -t * (vt.length() / mass_n(t)).min(FRICTION * jn)
            } else {
                DVec3::ZERO
            };
            let j = c.n * jn + jt;
            let apply = |s: &mut RigidState, k: usize, j: DVec3| {
                s.v += j / bodies[k].mass;
                s.w += inv_i[k] * (c.p - s.x).cross(j);
            };
            apply(&mut states[c.a], c.a, j);
            if let Some(b) = c.b {
                apply(&mut states[b], b, -j);
            }
        }
    }
}

/// Pressure force and torque (about each body's centre `centers[k]`) that the fluid exerts on
/// the boundary particles of every free solid, F_{b<-i} = m_i Psi_b (p_i / rho_i^2) gradW_ib,
/// over the fluid particles' `boundary` neighbour lists.
/// `free[body]` maps a boundary particle's body to its free-solid slot. Summed in fixed chunks
/// of fluid particles in order, so the result does not depend on the thread count.
#[allow(clippy::too_many_arguments)]
pub fn fluid_forces(
    free: &[Option<usize>],
    centers: &[DVec3],
    mass: f64,
    p: &[crate::Real],
    rho: &[crate::Real],
    boundary: &NeighborList,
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
                for (b, g) in boundary.pairs_of(i) {
                    let Some(slot) = free[body[b] as usize] else {
                        continue;
                    };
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
