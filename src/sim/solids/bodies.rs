//! The solids of a scene: shape, scripted motion and current pose of each, the signed distance
//! of a point to a solid in its current pose, and the leak guard.

use crate::scene::{Assets, Scene};
use crate::sim::solids::geometry::Shape;
use crate::sim::solids::motion::{Motion, VELOCITY_DT};
use crate::sim::solids::rigid::{RigidBody, RigidState};
use crate::sim::BuildError;
use crate::{Real, Vec3};
use glam::{DAffine3, DMat3, DVec3};

/// Where a moving solid is and how fast its points move: pose (rest -> world) and the affine
/// velocity field v(x) = A x + b (m/s) of its world points.
pub type Kinematics = (DAffine3, DMat3, DVec3);

/// Every solid of the scene, in `[[boundary]]` order.
#[derive(Clone, Debug)]
pub struct Bodies {
    /// Shapes in their rest placement.
    pub shapes: Vec<Shape>,
    /// Scripted motion of each solid (`None`: static).
    pub motions: Vec<Option<Motion>>,
    /// Mass properties of each free (two-way coupled) solid.
    pub free: Vec<Option<RigidBody>>,
    /// Current state of each free solid (mirrors the world state).
    free_state: Vec<Option<RigidState>>,
    poses: Vec<DAffine3>,
    inverse: Vec<DAffine3>,
}

/// Where a particle that leaked into a solid is put back: this fraction of a particle radius
/// in front of the surface.
const PUSH_OUT: f64 = 0.5;

impl Bodies {
    /// Builds the shapes (mesh and VDB entries from their loaded files in `assets`) and motions
    /// of `scene`; errors name the `boundary[i]` entry.
    pub fn new(scene: &Scene, assets: &Assets) -> Result<Self, BuildError> {
        let (r, h) = (scene.particle_radius, scene.support_radius());
        let mut shapes = Vec::with_capacity(scene.boundary.len());
        let mut motions = Vec::with_capacity(scene.boundary.len());
        let mut free = Vec::with_capacity(scene.boundary.len());
        for (i, b) in scene.boundary.iter().enumerate() {
            let entry = format!("boundary[{i}]");
            let shape =
                Shape::build(b, assets.get(&entry), r, h).map_err(|cause| BuildError::Solid {
                    entry: entry.clone(),
                    cause,
                })?;
            let (lo, hi) = shape.bounds();
            motions.push(Motion::new(b.motion(), (lo + hi) * 0.5));
            free.push(match b.density() {
                None => None,
                Some(rho) => Some(RigidBody::new(&shape, rho, r).ok_or_else(|| {
                    BuildError::Geometry {
                        entry: entry.clone(),
                        message: format!("the free solid holds no volume at the particle radius {r} m. Fix: enlarge it or lower particle_radius"),
                    }
                })?),
            });
            shapes.push(shape);
        }
        let n = shapes.len();
        let free_state = free
            .iter()
            .map(|f| f.as_ref().map(RigidBody::rest))
            .collect();
        Ok(Self {
            shapes,
            motions,
            free,
            free_state,
            poses: vec![DAffine3::IDENTITY; n],
            inverse: vec![DAffine3::IDENTITY; n],
        })
    }

    /// True when at least one solid moves (scripted or free).
    pub fn any_moving(&self) -> bool {
        self.motions.iter().any(Option::is_some) || self.free.iter().any(Option::is_some)
    }

    /// True when solid `k` is free (two-way coupled).
    pub fn is_free(&self, k: usize) -> bool {
        self.free[k].is_some()
    }

    /// Puts free solid `k` in `state`.
    pub fn set_free(&mut self, k: usize, state: RigidState) {
        let body = self.free[k].as_ref().expect("a free solid");
        self.poses[k] = DAffine3::from_translation(state.x)
            * DAffine3::from_quat(state.q)
            * DAffine3::from_translation(-body.center);
        self.inverse[k] = self.poses[k].inverse();
        self.free_state[k] = Some(state);
    }

    /// Pose and velocity field of every moving solid at time `t` (s) (`None`: static). Free
    /// solids are where [`Bodies::set_free`] put them.
    pub fn kinematics(&self, t: f64) -> Vec<Option<Kinematics>> {
        (0..self.shapes.len())
            .map(|k| {
                if let Some(s) = &self.free_state[k] {
                    // v(x) = v + w x (x - c): A = [w]x, b = v - w x c.
                    let a = DMat3::from_cols(
                        s.w.cross(DVec3::X),
                        s.w.cross(DVec3::Y),
                        s.w.cross(DVec3::Z),
                    );
                    return Some((self.poses[k], a, s.v - s.w.cross(s.x)));
                }
                self.motions[k].as_ref().map(|m| {
                    let now = m.pose(t);
                    let inv = now.inverse();
                    let before = m.pose(t - VELOCITY_DT) * inv;
                    let after = m.pose(t + VELOCITY_DT) * inv;
                    let s = 0.5 / VELOCITY_DT;
                    (
                        now,
                        (after.matrix3 - before.matrix3) * s,
                        (after.translation - before.translation) * s,
                    )
                })
            })
            .collect()
    }

    /// Puts every scripted solid in its pose at time `t` (s).
    pub fn set_time(&mut self, t: f64) {
        for (k, m) in self.motions.iter().enumerate() {
            if let Some(m) = m {
                self.poses[k] = m.pose(t);
                self.inverse[k] = self.poses[k].inverse();
            }
        }
    }

    /// Pose (rest -> world) of solid `k` at time `t` (s).
    pub fn pose_at(&self, k: usize, t: f64) -> DAffine3 {
        self.motions[k]
            .as_ref()
            .map_or(DAffine3::IDENTITY, |m| m.pose(t))
    }

    /// Current pose of solid `k`.
    pub fn pose(&self, k: usize) -> DAffine3 {
        self.poses[k]
    }

    /// Signed distance from world point `x` to solid `k` in its current pose (m), positive on
    /// the fluid side.
    pub fn fluid_distance(&self, k: usize, x: DVec3) -> f64 {
        self.shapes[k].fluid_distance(self.inverse[k].transform_point3(x))
    }

    /// Velocity (m/s) at time `t` of the material point of solid `k` that is at world point `x`.
    pub fn velocity_at(&self, k: usize, x: DVec3, t: f64) -> DVec3 {
        if let Some(s) = &self.free_state[k] {
            return s.v + s.w.cross(x - s.x);
        }
        let Some(m) = &self.motions[k] else {
            return DVec3::ZERO;
        };
        let rest = m.pose(t).inverse().transform_point3(x);
        let (a, b) = (m.pose(t - VELOCITY_DT), m.pose(t + VELOCITY_DT));
        (b.transform_point3(rest) - a.transform_point3(rest)) / (2.0 * VELOCITY_DT)
    }

    /// World bounds (m) of the solids over the time span `0..=end` (s), sampling the poses of
    /// moving solids 256 times.
    pub fn swept_bounds(&self, end: f64) -> (DVec3, DVec3) {
        let mut lo = DVec3::splat(f64::INFINITY);
        let mut hi = DVec3::splat(f64::NEG_INFINITY);
        for k in 0..self.shapes.len() {
            let samples = if self.motions[k].is_some() { 256 } else { 0 };
            for n in 0..=samples {
                let pose = self.pose_at(k, end * n as f64 / 256.0);
                for c in self.corners(k) {
                    let p = pose.transform_point3(c);
                    lo = lo.min(p);
                    hi = hi.max(p);
                }
            }
        }
        (lo, hi)
    }

    /// Fastest speed (m/s) of any corner of a scripted solid's bounding box over `0..=end`
    /// (s), sampled 256 times: an upper estimate for its boundary particles.
    pub fn max_speed(&self, end: f64) -> f64 {
        self.corner_speed((0..=256).map(|n| end * n as f64 / 256.0))
    }

    fn corner_speed(&self, times: impl Iterator<Item = f64> + Clone) -> f64 {
        let mut vmax: f64 = 0.0;
        for k in (0..self.shapes.len()).filter(|&k| self.motions[k].is_some()) {
            for t in times.clone() {
                let pose = self.pose_at(k, t);
                for c in self.corners(k) {
                    let v = self.velocity_at(k, pose.transform_point3(c), t);
                    vmax = vmax.max(v.length());
                }
            }
        }
        vmax
    }

    /// Corners of solid `k`'s bounding box at rest (m).
    fn corners(&self, k: usize) -> [DVec3; 8] {
        let (a, b) = self.shapes[k].bounds();
        std::array::from_fn(|c| {
            DVec3::new(
                if c & 1 == 0 { a.x } else { b.x },
                if c & 2 == 0 { a.y } else { b.y },
                if c & 4 == 0 { a.z } else { b.z },
            )
        })
    }

    /// The leak test of one fluid particle at `x` with velocity `v` against the solids `near`
    /// (those of its boundary neighbours): if it has leaked, i.e. lies between `skin` and
    /// `depth` m behind a surface, returns where it belongs (PUSH_OUT r in front of the
    /// surface) and its velocity without the component into the solid (relative to the solid's
    /// velocity at time `t`).
    pub fn leak_correction(
        &self,
        near: &[u32],
        x: Vec3,
        v: Vec3,
        r: f64,
        (skin, depth): (f64, f64),
        t: f64,
    ) -> Option<(Vec3, Vec3)> {
        let p = DVec3::new(x.x as f64, x.y as f64, x.z as f64);
        let mut vel = DVec3::new(v.x as f64, v.y as f64, v.z as f64);
        let mut pos = p;
        let mut moved = false;
        for &k in near {
            let k = k as usize;
            let d = self.fluid_distance(k, pos);
            if !(d < -skin && d > -depth) {
                continue;
            }
            let rest = self.inverse[k].transform_point3(pos);
            let n = self.poses[k]
                .transform_vector3(self.shapes[k].normal(rest, 0.25 * r))
                .normalize_or_zero();
            if n == DVec3::ZERO {
                continue;
            }
            pos += n * (PUSH_OUT * r - d);
            let vn = (vel - self.velocity_at(k, pos, t)).dot(n);
            if vn < 0.0 {
                vel -= n * vn;
            }
            moved = true;
        }
        moved.then(|| {
            (
                Vec3::new(pos.x as Real, pos.y as Real, pos.z as Real),
                Vec3::new(vel.x as Real, vel.y as Real, vel.z as Real),
            )
        })
    }

    /// True when `x` has leaked into one of the solids `near`: it lies between `skin` and
    /// `depth` m behind its surface.
    pub fn is_inside(&self, near: &[u32], x: Vec3, (skin, depth): (f64, f64)) -> bool {
        let p = DVec3::new(x.x as f64, x.y as f64, x.z as f64);
        near.iter().any(|&k| {
            let d = self.fluid_distance(k as usize, p);
            d < -skin && d > -depth
        })
    }
}
