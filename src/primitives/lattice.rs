//! The neighbourhood of one site of the seeding lattice (the cubic lattice of spacing d = 2r that
//! fluid is seeded on, at rest density), for the linear analyses of solver operators on it:
//! - the Rankine refinement's feedback gain (`sim::turbulence::rankine::gain`);
//! - the relaxed Jacobi's stability limit (`sim::pressure::iisph::jacobi_limit`);
//! - the particle shift's diffusion limit (`sim::shifting::diffusion_limit`).

use crate::primitives::kernel::CubicSpline;
use glam::DVec3;

/// The neighbour offsets y (m) of a lattice site of spacing `d` within the kernel's support, their
/// kernel gradients, and the lattice volume V = 1/(W(0) + sum_y W(|y|)) (m^3).
///
/// `edge` marks the offsets that lie on the support sphere itself (|y| = h to rounding, e.g. the
/// shell at 2d for the default support 4r): W and gradW vanish there (their `grad` is zero), but
/// other weights (the Rankine kernel's 1/2 r_c^2/|y|^2) do not, and whether the neighbour search
/// keeps such a pair is decided by the last bit of the positions.
pub struct SiteNeighbourhood {
    /// Offsets y = x_i - x_j to the neighbours (m).
    pub offsets: Vec<DVec3>,
    /// grad W(y) (1/m^4); zero on the support sphere.
    pub grad: Vec<DVec3>,
    /// Whether the offset lies on the support sphere.
    pub edge: Vec<bool>,
    /// V = 1/(W(0) + sum_y W(|y|)) (m^3).
    pub volume: f64,
}

impl SiteNeighbourhood {
    /// The neighbourhood for `kernel` on the lattice of spacing `d` (m).
    pub fn new(kernel: &CubicSpline, d: f64) -> Self {
        let h = kernel.support() as f64;
        let n = (h / d).ceil() as i64;
        let (mut offsets, mut grad, mut edge) = (Vec::new(), Vec::new(), Vec::new());
        let mut sum = kernel.w_zero() as f64;
        for a in -n..=n {
            for b in -n..=n {
                for c in -n..=n {
                    let y = DVec3::new(a as f64, b as f64, c as f64) * d;
                    let r = y.length();
                    let on_edge = (r - h).abs() <= 1e-6 * h;
                    if r > 0.0 && (r < h || on_edge) {
                        let g = if on_edge {
                            DVec3::ZERO
                        } else {
                            sum += kernel.w(r as crate::Real) as f64;
                            let g = kernel.grad_w(crate::vec3(y.to_array()), r as crate::Real);
                            DVec3::new(g.x as f64, g.y as f64, g.z as f64)
                        };
                        offsets.push(y);
                        grad.push(g);
                        edge.push(on_edge);
                    }
                }
            }
        }
        Self {
            offsets,
            grad,
            edge,
            volume: 1.0 / sum,
        }
    }
}

/// The largest value of `f(k)` over a 25^3 grid of wavevectors k (1/m) on the Brillouin zone
/// [0, pi/s]^3 of the lattice of spacing `s` (m), for a function that is even in each component
/// of k and symmetric under their permutations (cubic lattice): only the wedge a >= b >= c of
/// the grid is visited, which holds every value. 0 when every value is at most 0.
pub fn largest_over_zone(s: f64, mut f: impl FnMut(DVec3) -> f64) -> f64 {
    const STEPS: usize = 25;
    let step = std::f64::consts::PI / s / (STEPS - 1) as f64;
    let mut largest = 0.0f64;
    for a in 0..STEPS {
        for b in 0..=a {
            for c in 0..=b {
                largest = largest.max(f(DVec3::new(a as f64, b as f64, c as f64) * step));
            }
        }
    }
    largest
}
