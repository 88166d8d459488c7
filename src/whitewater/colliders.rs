//! The solids of the simulated scene at any time between frames, and the leak test the
//! simulation applies to fluid particles (`sim::solids::bodies`), applied to diffuse particles:
//! one that ends a substep behind a solid surface is put back half a particle radius in front
//! of it, without its velocity into the solid.

use crate::sim::solids::bodies::Bodies;
use crate::{Real, Vec3};
use glam::{DAffine3, DQuat, DVec3};

/// Where a diffuse particle that entered a solid is put back: this fraction of a particle
/// radius in front of the surface (the simulation's value).
const PUSH_OUT: f64 = 0.5;

/// The solids, with the recorded poses of free ones.
pub struct Colliders {
    bodies: Bodies,
    /// For free solids: the poses of `solids.csv`, (time, translation, rotation) by time.
    recorded: Vec<Vec<(f64, DVec3, DQuat)>>,
    /// Depth behind a surface (m) within which a point counts as inside (deeper points are on
    /// the far side of a thin solid).
    depth: f64,
}

impl Colliders {
    /// From the scene's solids and the rows of `solids.csv` (`frame,time,solid,tx,ty,tz,qx,qy,qz,qw`).
    /// `depth` (m) bounds the inside test.
    pub fn new(bodies: Bodies, solids_rows: &[String], depth: f64) -> Result<Self, String> {
        let mut recorded = vec![Vec::new(); bodies.shapes.len()];
        for (n, row) in solids_rows.iter().enumerate() {
            let c: Vec<f64> = row
                .split(',')
                .map(|s| s.trim().parse::<f64>())
                .collect::<Result<_, _>>()
                .map_err(|e| format!("solids.csv line {}: {e}", n + 2))?;
            if c.len() != 10 || c[2] < 0.0 || c[2] as usize >= recorded.len() {
                return Err(format!(
                    "solids.csv line {} has {} values or an unknown solid",
                    n + 2,
                    c.len()
                ));
            }
            let k = c[2] as usize;
            if bodies.is_free(k) {
                recorded[k].push((
                    c[1],
                    DVec3::new(c[3], c[4], c[5]),
                    DQuat::from_xyzw(c[6], c[7], c[8], c[9]).normalize(),
                ));
            }
        }
        for r in &mut recorded {
            r.sort_by(|a, b| a.0.total_cmp(&b.0));
        }
        Ok(Self {
            bodies,
            recorded,
            depth,
        })
    }

    /// Number of solids.
    pub fn len(&self) -> usize {
        self.bodies.shapes.len()
    }

    /// True without solids.
    pub fn is_empty(&self) -> bool {
        self.bodies.shapes.is_empty()
    }

    /// Pose (rest -> world) of solid `k` at time `t` (s): its scripted motion, or the recorded
    /// poses of a free solid interpolated linearly (translation) and spherically (rotation).
    pub fn pose(&self, k: usize, t: f64) -> DAffine3 {
        let rec = &self.recorded[k];
        if !self.bodies.is_free(k) || rec.is_empty() {
            return self.bodies.pose_at(k, t);
        }
        let at = rec.partition_point(|p| p.0 <= t);
        let (a, b) = match at {
            0 => (rec[0], rec[0]),
            n if n == rec.len() => (rec[n - 1], rec[n - 1]),
            n => (rec[n - 1], rec[n]),
        };
        let s = if b.0 > a.0 {
            ((t - a.0) / (b.0 - a.0)).clamp(0.0, 1.0)
        } else {
            0.0
        };
        DAffine3::from_rotation_translation(a.2.slerp(b.2, s), a.1.lerp(b.1, s))
    }

    /// Signed distance of `x` to solid `k` at time `t`, positive on the fluid side (m).
    pub fn distance(&self, k: usize, x: DVec3, t: f64) -> f64 {
        let rest = self.pose(k, t).inverse().transform_point3(x);
        self.bodies.shapes[k].fluid_distance(rest)
    }

    /// True when `x` is outside every solid at time `t` (s).
    pub fn is_free(&self, x: Vec3, t: f64) -> bool {
        let p = DVec3::new(x.x as f64, x.y as f64, x.z as f64);
        (0..self.len()).all(|k| {
            let d = self.distance(k, p, t);
            !(d < 0.0 && d > -self.depth)
        })
    }

    /// The leak test of a particle that moved from `from` to `x` over a substep ending at time
    /// `t` (s): when `x` is inside a solid and `from` was not, the particle goes back along its
    /// path to just past the surface it crossed (bisection, 20 halvings) before [`push_out`]
    /// moves it in front of that surface. Pushing out along the nearest surface alone is wrong
    /// where solids meet: a spray particle skimming the floor into the side of a box standing
    /// on it is nearest to the box's bottom face, and would be pushed through it into the
    /// floor. Where `from` is itself inside (a moving solid swept over the particle), the
    /// nearest surface is the way out. Returns whether the particle moved.
    ///
    /// [`push_out`]: Self::push_out
    pub fn leak_test(&self, from: Vec3, x: &mut Vec3, v: &mut Vec3, t: f64, r: f64) -> bool {
        if self.is_free(*x, t) {
            return false;
        }
        if self.is_free(from, t) {
            let (mut free, mut inside) = (0.0 as Real, 1.0 as Real);
            let end = *x;
            for _ in 0..20 {
                let mid = 0.5 * (free + inside);
                if self.is_free(from.lerp(end, mid), t) {
                    free = mid;
                } else {
                    inside = mid;
                }
            }
            *x = from.lerp(end, inside);
        }
        self.push_out(x, v, t, r)
    }

    /// The leak test at time `t` (s) for particle radius `r` (m): a point less than `depth`
    /// behind a surface goes to PUSH_OUT r in front of it and loses its velocity into the
    /// solid (relative to the solid's surface velocity). Where solids meet (a box on a floor),
    /// leaving one can enter the other, so the test is repeated up to four times until no solid
    /// moves the point. Returns whether it moved.
    pub fn push_out(&self, x: &mut Vec3, v: &mut Vec3, t: f64, r: f64) -> bool {
        let mut p = DVec3::new(x.x as f64, x.y as f64, x.z as f64);
        let mut vel = DVec3::new(v.x as f64, v.y as f64, v.z as f64);
        let mut moved = false;
        for _ in 0..4 {
            let before = moved;
            moved = false;
            self.push_out_once(&mut p, &mut vel, t, r, &mut moved);
            let again = moved;
            moved |= before;
            if !again {
                break;
            }
        }
        if moved {
            *x = Vec3::new(p.x as Real, p.y as Real, p.z as Real);
            *v = Vec3::new(vel.x as Real, vel.y as Real, vel.z as Real);
        }
        moved
    }

    fn push_out_once(&self, p: &mut DVec3, vel: &mut DVec3, t: f64, r: f64, moved: &mut bool) {
        for k in 0..self.len() {
            let pose = self.pose(k, t);
            let inv = pose.inverse();
            let rest = inv.transform_point3(*p);
            let shape = &self.bodies.shapes[k];
            let d = shape.fluid_distance(rest);
            if !(d < 0.0 && d > -self.depth) {
                continue;
            }
            let n = pose
                .transform_vector3(shape.normal(rest, 0.25 * r))
                .normalize_or_zero();
            if n == DVec3::ZERO {
                continue;
            }
            *p += n * (PUSH_OUT * r - d);
            // The solid's surface velocity, by central differences of its pose over 1 ms.
            let e = 1.0e-3;
            let vs = (self.pose(k, t + e).transform_point3(rest)
                - self.pose(k, t - e).transform_point3(rest))
                / (2.0 * e);
            let vn = (*vel - vs).dot(n);
            if vn < 0.0 {
                *vel -= n * vn;
            }
            *moved = true;
        }
    }
}
