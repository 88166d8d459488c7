//! Moving the diffuse particles from one cached frame to the next (Ihmsen et al. 2012, Sect. 5),
//! with substeps of each particle's own length, in the fluid velocity field interpolated
//! linearly in time between the two frames. Each particle is classified at every substep by its fluid neighbour count:
//! - spray is ballistic: du/dt = g - c_s u (exact for the constant step; c_s = 0 by default);
//! - foam moves with the fluid, x' = v_f(x) (midpoint rule), and spends its lifetime;
//! - bubbles rise and are dragged towards the fluid, du/dt = -k_b g + c_b (v_f - u) (exact for
//!   the step, so the result does not depend on the substep; the paper's per-step k_d is
//!   c_b times its 20 ms step).
//!
//! Diffuse particles do not interact, so each is advanced on its own: the result is the same
//! for any thread count and order.

use super::colliders::Colliders;
use super::diffuse::{Diffuse, Kind};
use super::fluid::FluidFrame;
use super::params::WhitewaterParams;
use crate::{Real, Vec3};
use rayon::prelude::*;

/// What one frame interval did to the diffuse particles.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct AdvectReport {
    /// The most substeps any particle took.
    pub substeps: u32,
    /// Substeps of all particles together (the stage's work).
    pub particle_substeps: u64,
    /// Foam particles whose lifetime ended.
    pub expired: usize,
    /// Particles that left the domain.
    pub escaped: usize,
    /// Leak-test corrections (particles put back out of solids).
    pub pushed_out: usize,
}

/// The world a diffuse particle moves in over one frame interval.
pub struct Interval<'a> {
    /// Fluid at the start of the interval.
    pub a: &'a FluidFrame,
    /// Fluid at its end.
    pub b: &'a FluidFrame,
    /// Time of `a` (s).
    pub t0: f64,
    /// Length of the interval (s).
    pub dt: f64,
    /// Gravity (m/s^2).
    pub gravity: Vec3,
    /// Particle radius (m).
    pub r: Real,
    /// Domain box (m): particles leaving it are deleted.
    pub domain: (Vec3, Vec3),
    /// The solids.
    pub colliders: &'a Colliders,
}

impl Interval<'_> {
    /// Fluid velocity and neighbour count at `x`, a fraction `s` into the interval.
    fn fluid(&self, x: Vec3, s: Real) -> (Vec3, f64) {
        let (va, na) = self.a.sample(x);
        let (vb, nb) = self.b.sample(x);
        (
            va * (1.0 - s) + vb * s,
            na as f64 * (1.0 - s as f64) + nb as f64 * s as f64,
        )
    }
}

/// At most this many substeps per particle and interval.
const MAX_SUBSTEPS: u32 = 256;

/// The farthest a diffuse particle travels in one substep, in particle radii: one particle
/// diameter, the spacing of the fluid the simulation resolves. The leak test catches every
/// crossing into a solid thicker than that, since it acts on points up to one kernel support
/// (4 radii at the default support) behind a surface.
const MAX_TRAVEL: f64 = 2.0;

/// The largest speed (m/s) a particle of `kind` with velocity `v` can reach over the next `left`
/// seconds when the fluid near it moves at most `fluid` m/s, with gravity `g` (m/s^2):
/// - spray: |v| + g left, since d|u|/dt = u/|u| . (g - c_s u) <= g;
/// - foam: the fluid's speed, which it moves with;
/// - bubbles: max(|v|, fluid + g k_b / c_b), since u relaxes exponentially from v towards the
///   terminal velocity v_f - k_b g / c_b and so stays a convex combination of the two.
fn speed_bound(
    kind: Kind,
    v: Vec3,
    fluid: Real,
    left: Real,
    g: Real,
    p: &WhitewaterParams,
) -> Real {
    match kind {
        Kind::Spray => v.length() + g * left,
        Kind::Foam => fluid,
        Kind::Bubble => v
            .length()
            .max(fluid + g * (p.buoyancy / p.bubble_drag) as Real),
    }
}

/// Advances every diffuse particle over the interval, deleting foam whose life ended and
/// particles that left the domain, and classifies the survivors at its end.
///
/// Each particle takes its own substeps: as long as its speed bound (`speed_bound`, with the
/// fluid's from [`FluidFrame::speed_bound`] of both frames) allows `MAX_TRAVEL` (2) particle radii
/// of travel, and at least dt / 256. A slow foam particle on a calm surface takes one or two,
/// spray in a jet as many as its speed needs. After every substep the leak test
/// ([`Colliders::leak_test`]) puts a particle that crossed into a solid back where it crossed.
pub fn advance(d: &mut Diffuse, w: &Interval<'_>, p: &WhitewaterParams) -> AdvectReport {
    let g = w.gravity;
    let g_len = g.length();
    let r = w.r as f64;
    let travel = MAX_TRAVEL * r;
    let h_min = w.dt / MAX_SUBSTEPS as f64;
    let inside = |x: Vec3| x.cmpge(w.domain.0).all() && x.cmple(w.domain.1).all();
    // (alive, escaped, pushed out, substeps) per particle.
    let fates: Vec<(bool, bool, u32, u32)> = (
        d.x.par_iter_mut(),
        d.v.par_iter_mut(),
        d.kind.par_iter_mut(),
        d.life.par_iter_mut(),
    )
        .into_par_iter()
        .with_min_len(64)
        .map(|(x, v, kind, life)| {
            let (mut pushed, mut steps, mut t) = (0, 0, 0.0f64);
            loop {
                let start = *x;
                let (vf0, n) = w.fluid(*x, (t / w.dt) as Real);
                *kind = Kind::of(n, p);
                let left = w.dt - t;
                let fluid = w.a.speed_bound(*x).max(w.b.speed_bound(*x));
                let bound = speed_bound(*kind, *v, fluid, left as Real, g_len, p) as f64;
                let mut h = if bound > 0.0 { travel / bound } else { left };
                h = h.max(h_min);
                let last = left - h < h_min;
                if last {
                    h = left;
                }
                let hr = h as Real;
                let mid = ((t + 0.5 * h) / w.dt) as Real;
                match kind {
                    Kind::Spray => {
                        if p.spray_drag == 0.0 {
                            *x += *v * hr + g * (0.5 * hr * hr);
                            *v += g * hr;
                        } else {
                            let c = p.spray_drag as Real;
                            let e = (-c * hr).exp();
                            let terminal = g / c;
                            *x += terminal * hr + (*v - terminal) * ((1.0 - e) / c);
                            *v = terminal + (*v - terminal) * e;
                        }
                    }
                    Kind::Foam => {
                        let (vm, _) = w.fluid(*x + vf0 * (0.5 * hr), mid);
                        *x += vm * hr;
                        *v = vm;
                        *life -= hr;
                    }
                    Kind::Bubble => {
                        let (vf, _) = w.fluid(*x, mid);
                        let c = p.bubble_drag as Real;
                        let e = (-c * hr).exp();
                        let terminal = vf - g * (p.buoyancy as Real / c);
                        let new = terminal + (*v - terminal) * e;
                        *x += (*v + new) * (0.5 * hr);
                        *v = new;
                    }
                }
                t = if last { w.dt } else { t + h };
                steps += 1;
                pushed += u32::from(w.colliders.leak_test(start, x, v, w.t0 + t, r));
                if !inside(*x) {
                    return (false, true, pushed, steps);
                }
                if *kind == Kind::Foam && *life <= 0.0 {
                    return (false, false, pushed, steps);
                }
                if last {
                    break;
                }
            }
            *kind = Kind::of(w.b.sample(*x).1 as f64, p);
            (true, false, pushed, steps)
        })
        .collect();
    let keep: Vec<bool> = fates.iter().map(|f| f.0).collect();
    let escaped = fates.iter().filter(|f| f.1).count();
    let removed = d.retain(&keep);
    AdvectReport {
        substeps: fates.iter().map(|f| f.3).max().unwrap_or(0),
        particle_substeps: fates.iter().map(|f| f.3 as u64).sum(),
        expired: removed - escaped,
        escaped,
        pushed_out: fates.iter().map(|f| f.2 as usize).sum(),
    }
}

/// Classifies every particle by its fluid neighbour count in `f`.
pub fn classify(d: &mut Diffuse, f: &FluidFrame, p: &WhitewaterParams) {
    d.kind
        .par_iter_mut()
        .zip(&d.x)
        .for_each(|(k, &x)| *k = Kind::of(f.sample(x).1 as f64, p));
}
