//! Micropolar SPH (Bender, Koschier, Kugelstadt, Weiler, "Turbulent micropolar SPH fluids with
//! foam", IEEE TVCG 2018; SCA 2017): every particle carries its own angular velocity w (rad/s),
//! a state of its own beside the vorticity omega = curl v of the flow. The two exchange momentum
//! through the transfer coefficient nu_t:
//!
//!   a_i     += nu_t (1/rho_i) sum_j m_j (w_i - w_j) x gradW_ij                  (linear, m/s^2)
//!   alpha_i  = (1/Theta) [ nu_t (1/rho_i) sum_j m_j (v_i - v_j) x gradW_ij - 2 nu_t w_i ]
//!              - (zeta / (Theta dt)) sum_j (m_j/rho_j) (w_i - w_j) W_ij          (rad/s^2)
//!   w_i     += dt alpha_i
//!
//! Boundary particles enter the sums with mass Psi_b = rho0 V_b (Akinci 2012), velocity v_b and
//! zero angular velocity, and are left out of the zeta smoothing, as in SPlisHSPlasH's
//! `MicropolarModel_Bender2017`. The fixed point of the spin equation is w = omega / 2, the
//! fluid's own angular velocity; nu_t > 0 then drives the flow with the curl of the spin field.
//! Unlike the Rankine refinement, nothing bounds the energy this exchange adds.

use crate::sim::view::StateView;
use crate::sim::viscosity::Artificial;
use crate::{Real, Vec3};

/// Micropolar parameters (scene `[turbulence]`, `model = "micropolar"`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Micropolar {
    /// Transfer coefficient nu_t (m^2/s).
    pub nu_t: Real,
    /// Inverse micro-inertia 1/Theta (1/m^2).
    pub inverse_inertia: Real,
    /// Angular viscosity zeta (m^2): zeta/Theta is the fraction of the spin difference to the
    /// neighbours that is smoothed away per step.
    pub zeta: Real,
}

impl Micropolar {
    /// The exchange of one step, from the state at its start (`state`, whose volumes it reads,
    /// and the angular velocities `spin`, rad/s): [`Exchange::at`] gives particle i's linear
    /// acceleration (m/s^2) and its angular velocity after `dt` (s). The fluid list must carry
    /// the kernel values W_ij of the zeta smoothing
    /// ([`crate::primitives::neighbors::NeighborList::w`]).
    ///
    /// The simulation evaluates it together with the artificial viscosity
    /// ([`crate::sim::viscosity::Artificial`]), in one loop over each particle's pairs: both read
    /// the same pairs and the same v_ij.
    pub fn exchange<'a>(&self, state: StateView<'a>, spin: &'a [Vec3], dt: Real) -> Exchange<'a> {
        assert_eq!(
            state.nb.fluid.w.len(),
            state.nb.fluid.pairs(),
            "micropolar SPH needs the fluid list built with kernel values (neighbors::rebuild with kernel_values)"
        );
        Exchange {
            model: *self,
            s: state,
            spin,
            dt,
        }
    }
}

/// One step's micropolar exchange over the state at its start ([`Micropolar::exchange`]).
pub struct Exchange<'a> {
    model: Micropolar,
    s: StateView<'a>,
    /// Angular velocities at the step's start (rad/s).
    spin: &'a [Vec3],
    /// Time step (s).
    dt: Real,
}

impl Exchange<'_> {
    /// Particle i's linear acceleration nu_t (1/rho_i) sum_j m_j (w_i - w_j) x gradW_ij
    /// (m/s^2), its angular velocity w_i + dt alpha_i (rad/s), the equations of the module, and
    /// the artificial viscosity's acceleration of `viscous` (m/s^2), summed in the same loops
    /// over the pairs (each sum in its own order, so the bits of separate passes).
    #[inline]
    pub fn at(&self, i: usize, viscous: &Artificial) -> (Vec3, Vec3, Vec3) {
        let Micropolar {
            nu_t,
            inverse_inertia: inv_theta,
            zeta,
        } = self.model;
        let StateView {
            mass,
            x,
            v,
            rho,
            volume,
            nb,
            bnd,
        } = self.s;
        let old = self.spin;
        let (fluid_viscosity, friction) = (viscous.has_fluid_term(), viscous.has_boundary_term());
        let w_i = old[i];
        let mut spin_curl = Vec3::ZERO;
        let mut curl = Vec3::ZERO;
        let mut smooth = Vec3::ZERO;
        let mut viscosity = Vec3::ZERO;
        let (xi, vi) = (x[i], v[i]);
        let values = &nb.fluid.w[nb.fluid.range(i)];
        for ((j, g), &w_ij) in nb.fluid.pairs_of(i).zip(values) {
            let dw = w_i - old[j];
            let vij = vi - v[j];
            spin_curl += dw.cross(g) * mass;
            curl += vij.cross(g) * mass;
            smooth += dw * (volume[j] * w_ij);
            if fluid_viscosity {
                viscosity += viscous.fluid_pair(xi, j, vij, g);
            }
        }
        for (b, g) in nb.boundary.pairs_of(i) {
            spin_curl += w_i.cross(g) * bnd.psi[b];
            curl += (vi - bnd.v[b]).cross(g) * bnd.psi[b];
            if friction {
                viscosity += viscous.boundary_pair(i, xi, vi, b, g);
            }
        }
        let inv_rho = 1.0 / rho[i];
        let alpha = (curl * (nu_t * inv_rho) - w_i * (2.0 * nu_t)) * inv_theta
            - smooth * (zeta * inv_theta / self.dt);
        (
            spin_curl * (nu_t * inv_rho),
            w_i + alpha * self.dt,
            viscosity,
        )
    }
}
