//! The coupling between fluid and solids, as steps of [`World`]: which solids each particle
//! touches, the two-way pressure coupling of free solids with their contacts, moving the solids,
//! and the leak guard.

use super::rigid;
use crate::sim::{Unstable, World};
use crate::Vec3;
use glam::DVec3;
use rayon::prelude::*;
use std::time::Instant;

impl World {
    /// For every fluid particle, the solids of its boundary neighbours as a bit mask (bit k mod
    /// 64 for solid k), from the current neighbour lists.
    pub(in crate::sim) fn near_solids(&self) -> Vec<u64> {
        if self.boundary.is_empty() {
            return Vec::new();
        }
        let body = &self.boundary.body;
        (0..self.nb.boundary.len())
            .into_par_iter()
            .map(|i| {
                self.nb
                    .boundary
                    .of(i)
                    .iter()
                    .fold(0u64, |m, &b| m | 1u64 << (body[b as usize] % 64))
            })
            .collect()
    }

    /// Solids whose bit is set in `mask`.
    fn solids_in(&self, mask: u64) -> Vec<u32> {
        (0..self.bodies.shapes.len() as u32)
            .filter(|k| mask & (1u64 << (k % 64)) != 0)
            .collect()
    }

    /// Free solids (Akinci et al. 2012 two-way coupling, see [`rigid`]): the pressure force of
    /// the step's solve and gravity accelerate them, contacts with the other solids stop them,
    /// and they drift over `dt` (s).
    pub(in crate::sim) fn couple_solids(&mut self, dt: f64) {
        if self.state.rigid.is_empty() {
            return;
        }
        let t0 = Instant::now();
        // Contacts are against the scripted solids where they are at the end of the step.
        self.bodies.set_time(self.state.time);
        let free_slot: Vec<Option<usize>> = {
            let mut n = 0;
            (0..self.bodies.shapes.len())
                .map(|k| {
                    self.bodies.is_free(k).then(|| {
                        n += 1;
                        n - 1
                    })
                })
                .collect()
        };
        let centers: Vec<DVec3> = self.state.rigid.iter().map(|s| s.x).collect();
        let nb = &self.nb.boundary;
        let forces = rigid::fluid_forces(
            &free_slot,
            &centers,
            self.params.mass as f64,
            &self.state.fluid.p,
            &self.rho,
            nb,
            &self.boundary.x,
            &self.boundary.psi,
            &self.boundary.body,
        );
        let g = DVec3::new(
            self.params.gravity.x as f64,
            self.params.gravity.y as f64,
            self.params.gravity.z as f64,
        );
        let time = self.state.time;
        let skin = self.params.leak_depth.0;
        let free: Vec<usize> = (0..free_slot.len())
            .filter(|&k| free_slot[k].is_some())
            .collect();
        let bodies: Vec<rigid::RigidBody> = free
            .iter()
            .map(|&k| self.bodies.free[k].clone().expect("free solid"))
            .collect();
        let mut states = self.state.rigid.clone();
        for (slot, body) in bodies.iter().enumerate() {
            let (f, torque) = forces[slot];
            body.accelerate(&mut states[slot], f, torque, g, dt);
        }
        let contacts: Vec<rigid::Contact> = free
            .iter()
            .enumerate()
            .flat_map(|(slot, &k)| self.contacts(k, slot, &states[slot], &free_slot, skin, time))
            .collect();
        let refs: Vec<&rigid::RigidBody> = bodies.iter().collect();
        rigid::solve_contacts(&refs, &mut states, &contacts);
        for s in &mut states {
            rigid::RigidBody::drift(s, dt);
        }
        // Position correction out of the deepest remaining overlap of each solid (half of it
        // against another free solid, which corrects the other half).
        for (slot, &k) in free.iter().enumerate() {
            let after = self.contacts(k, slot, &states[slot], &free_slot, skin, time);
            if let Some(c) = after.iter().max_by(|a, b| a.depth.total_cmp(&b.depth)) {
                let share = if c.b.is_some() { 0.5 } else { 1.0 };
                states[slot].x += c.n * (share * c.depth.max(0.0));
            }
        }
        self.state.rigid = states;
        self.times.integration += t0.elapsed();
    }

    /// Contacts of free solid `k` (free slot `slot`) in state `s` with every other solid (in
    /// its pose at the start of the step): its boundary particles closer than `skin` (m, their
    /// own depth behind its surface) plus a slop of a tenth of a radius to another solid's
    /// surface. The slop keeps a resting solid in contact from step to step.
    fn contacts(
        &self,
        k: usize,
        slot: usize,
        s: &rigid::RigidState,
        free_slot: &[Option<usize>],
        skin: f64,
        time: f64,
    ) -> Vec<rigid::Contact> {
        let body = self.bodies.free[k].as_ref().expect("free solid");
        let pose = glam::DAffine3::from_translation(s.x)
            * glam::DAffine3::from_quat(s.q)
            * glam::DAffine3::from_translation(-body.center);
        let b = &self.boundary;
        let others: Vec<usize> = (0..self.bodies.shapes.len()).filter(|&j| j != k).collect();
        let slop = 0.1 * self.params.particle_radius as f64;
        (0..b.len())
            .into_par_iter()
            .filter(|&i| b.body[i] as usize == k)
            .flat_map_iter(|i| {
                let r = b.rest[i];
                let p = pose.transform_point3(DVec3::new(r.x as f64, r.y as f64, r.z as f64));
                others.iter().filter_map(move |&j| {
                    let d = self.bodies.fluid_distance(j, p);
                    (d < skin + slop).then(|| {
                        let rest = self.bodies.pose(j).inverse().transform_point3(p);
                        let n = self
                            .bodies
                            .pose(j)
                            .transform_vector3(
                                self.bodies.shapes[j]
                                    .normal(rest, 0.25 * self.params.particle_radius as f64),
                            )
                            .normalize_or_zero();
                        rigid::Contact {
                            a: slot,
                            b: free_slot[j],
                            p,
                            n,
                            v_other: self.bodies.velocity_at(j, p, time),
                            depth: skin - d,
                        }
                    })
                })
            })
            .collect()
    }

    /// Scripted and free solids to their pose at the current time.
    pub(in crate::sim) fn move_solids(&mut self) {
        if self.bodies.any_moving() {
            let t = Instant::now();
            self.bodies.set_time(self.state.time);
            let mut slot = 0;
            for k in 0..self.bodies.shapes.len() {
                if self.bodies.is_free(k) {
                    self.bodies.set_free(k, self.state.rigid[slot]);
                    slot += 1;
                }
            }
            self.boundary
                .move_to(&self.bodies, self.state.time, self.params.kernel.support());
            self.times.integration += t.elapsed();
        }
    }

    /// The leak guard (scene `solver.leak_guard`): particles that ended the step behind a
    /// solid's boundary particle layer (less than a support radius behind its surface) go back
    /// out (see [`Bodies::leak_correction`]). In front of that layer the boundary pushes a
    /// particle out by itself; a thin film resting on a wall sits there, a little behind the
    /// declared surface, at rest density. Only particles that had a boundary neighbour are tested:
    /// the CFL step (which includes the solids' speeds) keeps every other particle more than a
    /// support radius minus a diameter away from any surface.
    pub(in crate::sim) fn guard_leaks(&mut self, near: &[u64]) {
        if !self.params.leak_guard || near.is_empty() {
            return;
        }
        let t0 = Instant::now();
        let r = self.params.particle_radius as f64;
        let depth = self.params.leak_depth;
        let time = self.state.time;
        let f = &self.state.fluid;
        let fixes: Vec<(usize, Vec3, Vec3)> = near
            .par_iter()
            .enumerate()
            .filter(|(_, &m)| m != 0)
            .filter_map(|(i, &m)| {
                let solids = self.solids_in(m);
                self.bodies
                    .leak_correction(&solids, f.x[i], f.v[i], r, depth, time)
                    .map(|(x, v)| (i, x, v))
            })
            .collect();
        self.state.leak_corrections += fixes.len() as u64;
        let f = &mut self.state.fluid;
        for (i, x, v) in fixes {
            f.x[i] = x;
            f.v[i] = v;
        }
        self.times.integration += t0.elapsed();
    }

    /// Fluid particles that have leaked into a solid (behind its boundary particle layer, less
    /// than a support radius behind its surface) in the current state: 0 unless a leak got past
    /// the guard (or the guard is off).
    pub fn inside_solids(&mut self) -> Result<u64, Unstable> {
        self.update_neighborhood()?;
        let near = self.near_solids();
        let depth = self.params.leak_depth;
        let x = &self.state.fluid.x;
        Ok(near
            .par_iter()
            .enumerate()
            .filter(|(i, &m)| m != 0 && self.bodies.is_inside(&self.solids_in(m), x[*i], depth))
            .count() as u64)
    }

    /// Index and pose (rest placement -> world) of every moving solid, scripted or free.
    pub fn solid_poses(&self) -> Vec<(usize, glam::DAffine3)> {
        (0..self.bodies.shapes.len())
            .filter(|&k| self.bodies.motions[k].is_some() || self.bodies.is_free(k))
            .map(|k| (k, self.bodies.pose(k)))
            .collect()
    }
}
