//! Rankine vortex turbulence refinement (Wang, Liu, Ban, Xu, Zhou, Kosinka, The Visual Computer
//! 2020), Algorithm 1 lines 1-6, in a form that feeds back only what the step dissipated and,
//! in the linear analysis on the seeding lattice, cannot amplify.
//!
//! Each fluid particle j is the core of a Rankine vortex whose strength is the vorticity the
//! last step dissipated there, dOmega_j. Its induced velocity at a neighbour i (Eqs. 9, 13-15) is
//!
//!   dv_{j->i} = 1/2 dOmega_j x x_ij                  for r = |x_ij| <= r_c   (rigid core)
//!   dv_{j->i} = r_c^2 / (2 r) dOmega_j x e_ij         for r > r_c             (Eq. 15)
//!
//! i.e. dv_i = sum_j 1/2 min(1, r_c^2/r^2) dOmega_j x x_ij (m/s), with e_ij = x_ij / r the
//! radial unit vector from the vortex centre x_j to x_i (the velocity direction e' of Eq. 12 is
//! then perpendicular to both e_ij and dOmega_j, as the paper requires), gathered over fluid
//! neighbours only (boundary particles carry no vorticity, Sect. 4.3).
//!
//! **One step** (the four choices below are where this reading of the paper is made precise):
//! 1. omega_i^n by Eq. (6) over fluid neighbours (1/s).
//! 2. The dissipated vorticity, measured against the *refined* previous state omega~^{n-1}
//!    (Fig. 8: refine "the dissipated vorticity field", green, not the vorticity itself, yellow):
//!
//!      dOmega_i = max(0, |omega~_i^{n-1}| - |omega_i^n|) omega_i^n / |omega_i^n|      (1/s)
//!
//!    Only a loss of magnitude is fed back, along the vorticity the particle has now: vorticity
//!    that the flow produces (at obstacles, at impacts) or turns is left alone, and a fluid at
//!    rest stays at rest. (The vector difference omega^{n-1} - omega^n of Eq. (7) opposes every
//!    change, production included, and pumped a hydrostatic column; measured, docs/study.md.)
//! 3. The core radius r_c = beta r_c*, where r_c* is computed at start-up for the kernel and
//!    support factor in use so that the refinement's peak lattice feedback gain is exactly 1
//!    ([`gain`]; 0.899 r for the cubic spline at h = 4r). With `core = "oseen"` Eq. (11)
//!    stays visible as a cap: r_c = beta min(sqrt(4 alpha nu dt), r_c*). The paper's own
//!    condition, r_c smaller than the particle radius (Sect. 4.3), holds for every beta at the
//!    default support and above; at support factors 2.5 and 3, r_c* is 1.95 r and 1.18 r, still
//!    below one spacing.
//! 4. v^n += dv, with dv from dOmega by the gather sum above; then the refined state
//!    omega~^n = omega^n + curl(dv) = curl(v^n + dv) (Eq. 6 is linear) becomes the previous
//!    state of the next step. It is summed in the viscosity pass that follows, which visits the
//!    same pairs, so it costs no neighbour pass of its own.
//!
//! **Why it cannot amplify** (a linear analysis on the seeding lattice at rest density with full
//! kernel support: the magnitude-only dOmega is nonlinear, and free surfaces, walls and
//! disordered particles are outside it; the tests check the flows). Per lattice mode the step
//! keeps a factor s of the refined
//! vorticity, dOmega is (1 - s) of it, and the refinement gives back g (1 - s) where g <= beta^2
//! is the lattice gain of [`gain`]. The mode's factor per step is s + g (1 - s), between s and 1:
//! an effective viscosity nu (1 - g) >= 0, the criterion the paper applies to micropolar SPH
//! (nu_t <= nu, Sect. 5). No energy cap is needed, and none is applied: beta sets which fraction
//! of the dissipation is restored (beta^2 at the gain's peak), independent of the time step.
//!
//! A uniform dOmega over a symmetric neighbourhood and a rigid rotation (dOmega = 0) both add
//! nothing; beta = 0 gives r_c = 0 and leaves the velocity bit for bit unchanged.
//!
//! **Every k-th step** (`turbulence.interval = k`; for the Rankine sum here, for the potential
//! induction in [`potential`]): steps 1 and 2 run every
//! step and their dOmega is summed per particle; step 4 gives the sum back on every k-th step
//! ([`Rankine::refine`]). The bound above holds for the k-step factor s^k + g (1 - s^k). The
//! default is k = 3 ([`crate::scene::DEFAULT_INTERVAL`]): on the tests' flows it restored what
//! every step restores (the 20 d Taylor-Green closure 29.8 % against 29.3 %, the river wake
//! +20.4 % against +22.5 % at beta 1) for about half the extra cost (docs/study.md, "The
//! refinement every k-th step"); k = 1 is Algorithm 1 as written.
//!
//! **The potential induction** (`turbulence.induction = "potential"`, [`potential`]) replaces
//! step 4's sum, whose gain falls as k^2 towards long waves (0.05 for a 20 d Taylor-Green cell),
//! by the cores superposed over the whole fluid, dv = s beta^2 curl psi with -lap psi = dOmega,
//! and measures dOmega in step 2 with the physical viscosity's loss kept back
//! ([`Rankine::dissipated_keeping`]). Steps 1 and 2 and the refined state are the same; with
//! `interval` k its corrections are spaced out too (3 by default), psi relaxed every step.

pub mod gain;
pub mod potential;

use crate::primitives::kernel::CubicSpline;
use crate::scene::{CoreRadius, Induction, Turbulence};
use crate::sim::Neighborhood;
use crate::{Real, Vec3};
use potential::Potential;
use rayon::prelude::*;

/// The refinement's parameters.
#[derive(Clone, Copy, Debug)]
pub struct Rankine {
    /// Viscous-core control beta (0..1): r_c = beta r_c*.
    pub beta: Real,
    /// r_c* (m): the core radius whose peak lattice gain is 1 ([`gain::unit_core_radius`]).
    pub unit_core: Real,
    /// Eq. (11) cap sqrt(4 alpha nu dt) on the core, with the Oseen parameter alpha and the
    /// kinematic viscosity nu (m^2/s), when the scene asks for `core = "oseen"`.
    pub oseen: Option<(Real, Real)>,
    /// The potential induction (`induction = "potential"`) in place of the Rankine sum.
    pub potential: Option<Potential>,
    /// Steps between give-backs (`turbulence.interval`, at least 1): see [`Rankine::refines_at`].
    pub interval: u32,
}

/// What one refinement did.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct RefineReport {
    /// Core radius r_c of the step (m).
    pub core_radius: f64,
}

impl Rankine {
    /// From the scene's `[turbulence]` table, for `kernel` on the seeding lattice of spacing
    /// `spacing` (m); `fluid_nu` (m^2/s) is the fluid's kinematic viscosity (0 when the viscosity
    /// model has none), the default of `turbulence.nu` under `core = "oseen"` and of
    /// `turbulence.physical_nu` under `induction = "potential"`.
    pub fn new(t: &Turbulence, kernel: &CubicSpline, spacing: Real, fluid_nu: f64) -> Self {
        Self {
            potential: (t.induction == Induction::Potential)
                .then(|| Potential::new(kernel, spacing as f64, t.physical_nu.unwrap_or(fluid_nu))),
            beta: t.beta as Real,
            unit_core: gain::unit_core_radius(kernel, spacing as f64) as Real,
            oseen: (t.core == CoreRadius::Oseen)
                .then(|| (t.alpha as Real, t.nu.unwrap_or(fluid_nu) as Real)),
            interval: t.give_back_interval().max(1),
        }
    }

    /// Whether the step that follows `steps` completed steps gives back the dissipated
    /// vorticity: every step with `interval` 1, else every `interval`-th step (3 by default) from
    /// the first on ([`Rankine::refine`]).
    pub fn refines_at(&self, steps: u64) -> bool {
        steps.is_multiple_of(self.interval as u64)
    }

    /// Core radius r_c (m) for a step of `dt` s: beta r_c*, or with the Oseen cap
    /// beta min(sqrt(4 alpha nu dt), r_c*) (Eq. 11).
    pub fn core_radius(&self, dt: Real) -> Real {
        let core = match self.oseen {
            Some((alpha, nu)) => (4.0 * alpha * nu * dt).sqrt().min(self.unit_core),
            None => self.unit_core,
        };
        self.beta * core
    }

    /// dOmega_i = max(0, |omega~_prev| - |omega|) omega / |omega| (1/s): the magnitude the step
    /// dissipated, along the current vorticity.
    #[inline]
    pub fn dissipated(refined_prev: Vec3, omega: Vec3) -> Vec3 {
        Self::dissipated_keeping(refined_prev, omega, 0.0)
    }

    /// [`Rankine::dissipated`] with `kept` (1/s), the magnitude the physical viscosity removed,
    /// not counted as dissipated: max(0, |omega~_prev| - kept - |omega|) omega / |omega|.
    #[inline]
    pub fn dissipated_keeping(refined_prev: Vec3, omega: Vec3, kept: Real) -> Vec3 {
        let (before, now) = ((refined_prev.length() - kept).max(0.0), omega.length());
        if before > now && now > 0.0 {
            omega * ((before - now) / now)
        } else {
            Vec3::ZERO
        }
    }

    /// Algorithm 1, lines 3-6 with the potential induction ([`potential`]) in place of the
    /// Rankine sum, from the pair sums that pass 2 of the neighbour build took
    /// (`fluid_sums`, `boundary_sums`; [`Potential::induce`]): dOmega with the physical viscous
    /// loss kept back, one sweep of -lap psi = dOmega, and on a `give_back` step (every step
    /// with `interval` 1, else every k-th, [`Rankine::refines_at`]) v += s beta^2 curl psi of
    /// the potentials summed in `pending` since the last, with no pass over the pairs of its
    /// own. `mass` is the particle mass (kg) and `rho` the fluid densities (kg/m^3). As for
    /// [`Rankine::refine`], the caller then stores the refined vorticity in `omega_prev`.
    #[allow(clippy::too_many_arguments)]
    pub fn refine_potential(
        &self,
        potential: &Potential,
        v: &mut [Vec3],
        psi: &mut [Vec3],
        pending: &mut [Vec3],
        give_back: bool,
        omega: &[Vec3],
        omega_prev: &[Vec3],
        has_prev: bool,
        mass: Real,
        rho: &[Real],
        fluid_sums: &[potential::FluidSums],
        boundary_sums: &[potential::BoundarySums],
        dt: Real,
    ) -> RefineReport {
        let report = RefineReport {
            core_radius: self.core_radius(dt) as f64,
        };
        if !has_prev || self.beta <= 0.0 {
            return report;
        }
        potential.induce(
            self.beta,
            dt,
            give_back,
            self.interval > 1,
            v,
            psi,
            pending,
            omega,
            omega_prev,
            mass,
            rho,
            fluid_sums,
            boundary_sums,
        );
        report
    }

    /// Algorithm 1, lines 3-6: v += dv for the vorticity `omega` of this step (Eq. 6) and the
    /// refined vorticity of the last step in `omega_prev`. Without a previous state (the first
    /// step) nothing is added. The caller then stores this step's refined vorticity, the curl of
    /// the refined velocity (omega^n + curl(dv), by linearity), in `omega_prev`: the simulation
    /// takes it from the viscosity pass, which visits the same pairs ([`crate::sim::viscosity`]).
    ///
    /// Line 3's dOmega is added to `pending` (zero between calls with `interval` 1);
    /// lines 4-6 run when `give_back` is set (every step, or with `interval` k > 1 every k-th,
    /// [`Rankine::refines_at`]), with the sum in place of dOmega, which then starts again from
    /// zero. The gather, the refinement's own pair pass, then costs 1/k; the loss is still
    /// measured per step, so what is given back is the sum of the steps' own clipped losses. (A
    /// loss measured once over the k steps, against the refined state of k steps back, gave back
    /// two thirds as much on a slow vortex: docs/study.md, "The refinement every k-th step".) Per
    /// lattice mode the k steps keep s^k of the refined vorticity and pending holds
    /// (1 - s) (s^{k-1} + ... + 1) = 1 - s^k of it, so the factor over the k steps is
    /// s^k + g (1 - s^k): again between s^k and 1, the bound of the module's analysis.
    #[allow(clippy::too_many_arguments)]
    pub fn refine(
        &self,
        x: &[Vec3],
        v: &mut [Vec3],
        omega: &[Vec3],
        omega_prev: &[Vec3],
        has_prev: bool,
        pending: &mut [Vec3],
        give_back: bool,
        nb: &Neighborhood,
        dt: Real,
    ) -> RefineReport {
        let rc = self.core_radius(dt);
        let report = RefineReport {
            core_radius: rc as f64,
        };
        if !has_prev || rc <= 0.0 {
            return report;
        }
        pending
            .par_iter_mut()
            .zip(omega_prev)
            .zip(omega)
            .with_min_len(1024)
            .for_each(|((sum, &p), &w)| *sum += Self::dissipated(p, w));
        if give_back {
            let rc2 = rc * rc;
            // dv_i reads positions and dOmega only, so it is added to v_i in place.
            let d_omega: &[Vec3] = pending;
            v.par_iter_mut()
                .enumerate()
                .with_min_len(256)
                .for_each(|(i, vi)| *vi += velocity_correction(i, x, d_omega, nb, rc2));
            pending.fill(Vec3::ZERO);
        }
        report
    }
}

/// dv_i = sum_j 1/2 min(1, r_c^2 / r^2) dOmega_j x x_ij (m/s): the velocity induced at fluid
/// particle `i` by the Rankine vortices of its fluid neighbours, for core radius squared `rc2`.
#[inline]
pub fn velocity_correction(
    i: usize,
    x: &[Vec3],
    d_omega: &[Vec3],
    nb: &Neighborhood,
    rc2: Real,
) -> Vec3 {
    let (mut dv, xi) = (Vec3::ZERO, x[i]);
    for &j in nb.fluid.of(i) {
        let j = j as usize;
        let xij = xi - x[j];
        let r2 = xij.length_squared();
        let f = if r2 <= rc2 { 0.5 } else { 0.5 * rc2 / r2 };
        dv += d_omega[j].cross(xij) * f;
    }
    dv
}
