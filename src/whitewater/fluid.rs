//! One cached fluid frame as the whitewater stage sees it: particles in z-order with a cell
//! grid of the kernel's support, and the two interpolants the diffuse particles need, the
//! fluid velocity and the fluid neighbour count at any point.

use crate::io::ply::{PointCloud, NO_ID};
use crate::primitives::kernel::CubicSpline;
use crate::primitives::neighbors::{morton, permute, z_order, Grid};
use crate::{Real, Vec3};
use glam::IVec3;
use rustc_hash::FxHashMap;

/// A fluid frame, sorted for neighbour queries.
pub struct FluidFrame {
    /// Positions (m), in z-order.
    pub x: Vec<Vec3>,
    /// Velocities (m/s).
    pub v: Vec<Vec3>,
    /// Stable particle ids.
    pub id: Vec<u32>,
    /// Cell grid of cell size h over `x`.
    pub grid: Grid,
    /// The kernel (support h = the simulation's).
    pub kernel: CubicSpline,
    /// Per grid cell (Morton key), the largest fluid speed within two cells of it (m/s).
    speed_bound: FxHashMap<u64, Real>,
}

impl FluidFrame {
    /// From a frame's point cloud, or the reason it cannot serve (no velocity or no ids).
    pub fn new(cloud: &PointCloud, h: Real) -> Result<Self, String> {
        if !(cloud.has[3] && cloud.has[4] && cloud.has[5]) {
            return Err("it has no velocity (vx vy vz)".into());
        }
        if !cloud.has_id || cloud.particles.iter().any(|p| p.1 == NO_ID) {
            return Err("it has no particle `id` property".into());
        }
        let x: Vec<Vec3> = cloud
            .particles
            .iter()
            .map(|p| Vec3::new(p.0[0] as Real, p.0[1] as Real, p.0[2] as Real))
            .collect();
        let v: Vec<Vec3> = cloud
            .particles
            .iter()
            .map(|p| Vec3::new(p.0[3] as Real, p.0[4] as Real, p.0[5] as Real))
            .collect();
        let id: Vec<u32> = cloud.particles.iter().map(|p| p.1).collect();
        let perm = z_order(&x, h);
        let (x, v, id) = (permute(&x, &perm), permute(&v, &perm), permute(&id, &perm));
        let grid = Grid::build(&x, h);
        let speed_bound = speed_bounds(&grid, &v);
        Ok(Self {
            x,
            v,
            id,
            grid,
            kernel: CubicSpline::new(h),
            speed_bound,
        })
    }

    /// An upper bound of the interpolated fluid speed (m/s) at every point within one cell
    /// size h of `x`: the largest speed of the fluid particles within two cells of `x`'s cell,
    /// which holds every particle within 2h of `x` (the support of every such point); 0 where
    /// there is no fluid near.
    pub fn speed_bound(&self, x: Vec3) -> Real {
        let key = morton(self.grid.cell(x));
        self.speed_bound.get(&key).copied().unwrap_or(0.0)
    }

    /// Number of particles.
    pub fn len(&self) -> usize {
        self.x.len()
    }

    /// True without particles.
    pub fn is_empty(&self) -> bool {
        self.x.is_empty()
    }

    /// The Shepard-interpolated fluid velocity sum_j v_j W(x - x_j) / sum_j W(x - x_j) (m/s) and
    /// the number of fluid particles within the support of `x`. Zero velocity without any.
    pub fn sample(&self, x: Vec3) -> (Vec3, u32) {
        let h = self.kernel.support();
        let (mut sv, mut sw, mut n) = (Vec3::ZERO, 0.0, 0u32);
        self.grid.visit(&self.x, x, h * h, |j, _, r2| {
            let w = self.kernel.w(r2.sqrt());
            sv += self.v[j] * w;
            sw += w;
            n += 1;
        });
        if sw > 0.0 {
            (sv / sw, n)
        } else {
            (Vec3::ZERO, n)
        }
    }
}

/// Per cell within two cells of an occupied one, the largest fluid speed of the occupied cells
/// within two cells of it (m/s). Written by hand: a max-dilation over a sparse grid, which is
/// 125 hash updates per occupied cell.
fn speed_bounds(grid: &Grid, v: &[Vec3]) -> FxHashMap<u64, Real> {
    let mut out: FxHashMap<u64, Real> = FxHashMap::default();
    for (c, start, end) in grid.occupied() {
        let top = v[start..end]
            .iter()
            .map(|v| v.length())
            .fold(0.0 as Real, Real::max);
        for dz in -2..=2 {
            for dy in -2..=2 {
                for dx in -2..=2 {
                    let e = out.entry(morton(c + IVec3::new(dx, dy, dz))).or_insert(0.0);
                    *e = e.max(top);
                }
            }
        }
    }
    out
}
