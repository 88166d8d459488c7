//! The simulation's parameters: everything derived from the scene that stays fixed during a run,
//! with the model choices as enums (static dispatch in the step).

use crate::primitives::kernel::CubicSpline;
use crate::scene::{Scene, SolverKind, SurfaceTensionModel, TurbulenceModel, ViscosityModel};
use crate::sim::pressure::dfsph::DfsphParams;
use crate::sim::pressure::iisph::{self, IisphParams};
use crate::sim::turbulence::micropolar::Micropolar;
use crate::sim::turbulence::rankine::Rankine;
use crate::{vec3, Real, Vec3};

/// Everything derived from the scene that stays fixed during a run.
#[derive(Clone, Debug)]
pub struct Params {
    /// Particle radius r (m).
    pub particle_radius: Real,
    /// Smoothing kernel (support radius h = support_factor r).
    pub kernel: CubicSpline,
    /// Rest density rho0 (kg/m^3).
    pub rho0: Real,
    /// Fluid particle mass (kg): rho0 over the kernel sum of the seeding lattice.
    pub mass: Real,
    /// Gravity (m/s^2).
    pub gravity: Vec3,
    /// Viscosity model and coefficients.
    pub viscosity: Viscosity,
    /// Akinci 2013 surface tension coefficient gamma (0: off).
    pub surface_tension: Real,
    /// The pressure solver and its settings.
    pub pressure: Pressure,
    /// The turbulence model, if any.
    pub turbulence: Turbulence,
    /// Time-step control.
    pub time_step: TimeStep,
    /// Particles leaving this box (m) are removed.
    pub domain: (Vec3, Vec3),
    /// Instability guard: the largest allowed particle speed (m/s).
    pub max_speed: f64,
    /// Impact guard: largest measured compression after a step (fraction of rho0); 0 = off.
    pub max_compression: f64,
    /// Particle shifting (`solver.shifting` > 0), if on.
    pub shifting: Option<crate::sim::shifting::Shifting>,
    /// Instability guard on rho/rho0.
    pub max_density_ratio: f64,
    /// Whether leaked particles are put back out of solids.
    pub leak_guard: bool,
    /// Depth range (m) behind a solid surface in which a fluid particle has leaked: from the
    /// boundary particle layer (where the boundary stops pushing it out and starts pulling it
    /// in) to one kernel support.
    pub leak_depth: (f64, f64),
}

/// Viscosity model and coefficients.
#[derive(Clone, Copy, Debug)]
pub struct Viscosity {
    /// The model (`viscosity.model`).
    pub model: ViscosityModel,
    /// Its coefficient: kinematic viscosity nu (m^2/s) for the artificial viscosity, epsilon
    /// (dimensionless) for XSPH.
    pub coefficient: Real,
    /// Friction against solids nu_b (m^2/s; 0: free slip).
    pub boundary: Real,
}

/// The pressure solver.
#[derive(Clone, Copy, Debug)]
pub enum Pressure {
    /// IISPH (Ihmsen et al. 2014).
    Iisph(IisphParams),
    /// DFSPH (Bender & Koschier 2017): divergence and density solvers.
    Dfsph(DfsphParams),
}

/// The turbulence model.
#[derive(Clone, Copy, Debug)]
pub enum Turbulence {
    /// None: plain SPH.
    None,
    /// The Rankine vortex refinement of Wang et al. 2020.
    Rankine(Rankine),
    /// Micropolar SPH (Bender et al. 2018).
    Micropolar(Micropolar),
    /// Vorticity confinement with coefficient epsilon (m/s).
    Confinement {
        /// Confinement strength epsilon (m/s).
        epsilon: Real,
    },
}

impl Turbulence {
    /// The Rankine refinement, if it is the model.
    pub fn rankine(&self) -> Option<Rankine> {
        match *self {
            Self::Rankine(r) => Some(r),
            _ => None,
        }
    }

    /// The micropolar model, if it is the model.
    pub fn micropolar(&self) -> Option<Micropolar> {
        match *self {
            Self::Micropolar(m) => Some(m),
            _ => None,
        }
    }

    /// The confinement strength epsilon (m/s), if vorticity confinement is the model and acts.
    pub fn confinement(&self) -> Option<Real> {
        match *self {
            Self::Confinement { epsilon } if epsilon > 0.0 => Some(epsilon),
            _ => None,
        }
    }
}

/// Time-step control.
#[derive(Clone, Copy, Debug)]
pub struct TimeStep {
    /// CFL factor lambda: dt = lambda 2r / max|v|.
    pub cfl_factor: f64,
    /// Smallest adaptive step (s).
    pub dt_min: f64,
    /// Largest adaptive step (s).
    pub dt_max: f64,
    /// Fixed step (s), replacing the CFL step.
    pub fixed: Option<f64>,
}

/// What the world builder measures from the seeded scene before the parameters are fixed.
pub(crate) struct Derived {
    /// The smoothing kernel.
    pub kernel: CubicSpline,
    /// Fluid particle mass (kg).
    pub mass: Real,
    /// The domain box (m).
    pub domain: (Vec3, Vec3),
    /// The speed guard (m/s).
    pub max_speed: f64,
    /// The leak guard's depth range (m).
    pub leak_depth: (f64, f64),
}

impl Params {
    /// The parameters of `scene`, with what the builder measured in `d`.
    pub(crate) fn new(scene: &Scene, d: Derived) -> Self {
        let sv = &scene.solver;
        let t = &scene.turbulence;
        let rho0 = scene.rest_density as Real;
        let r = scene.particle_radius;
        // Only IISPH relaxes its Jacobi iteration; DFSPH's solver does not read omega.
        let omega = if sv.kind == SolverKind::Iisph {
            let cap = iisph::JACOBI_MARGIN * iisph::jacobi_limit(&d.kernel, 2.0 * r);
            if sv.omega > cap {
                log::warn!(
                    "solver.omega = {} makes IISPH's relaxed Jacobi diverge or nearly so at support_factor {} (its limit there is {:.3}); using {:.3}",
                    sv.omega,
                    scene.support_factor,
                    cap / iisph::JACOBI_MARGIN,
                    cap
                );
            }
            sv.omega.min(cap)
        } else {
            sv.omega
        };
        let iisph = IisphParams {
            rho0,
            mass: d.mass,
            tolerance: sv.max_avg_density_error,
            peak_tolerance: sv.peak_density_error,
            min_iterations: sv.min_iterations,
            max_iterations: sv.max_iterations,
            omega: omega as Real,
        };
        let pressure = match sv.kind {
            SolverKind::Iisph => Pressure::Iisph(iisph),
            SolverKind::Dfsph => Pressure::Dfsph(DfsphParams {
                density: iisph,
                divergence_tolerance: sv.divergence_tolerance,
            }),
        };
        let turbulence = match t.model {
            TurbulenceModel::None => Turbulence::None,
            TurbulenceModel::Rankine => Turbulence::Rankine(Rankine::new(
                t,
                &d.kernel,
                (2.0 * r) as Real,
                if scene.viscosity.model == crate::scene::ViscosityModel::Artificial {
                    scene.viscosity.coefficient
                } else {
                    0.0
                },
            )),
            TurbulenceModel::Micropolar => Turbulence::Micropolar(Micropolar {
                nu_t: t.nu_t as Real,
                inverse_inertia: t.inverse_inertia as Real,
                zeta: t.zeta as Real,
            }),
            TurbulenceModel::VorticityConfinement => Turbulence::Confinement {
                epsilon: t.epsilon as Real,
            },
        };
        Self {
            particle_radius: r as Real,
            kernel: d.kernel,
            rho0,
            mass: d.mass,
            gravity: vec3(scene.gravity),
            viscosity: Viscosity {
                model: scene.viscosity.model,
                coefficient: scene.viscosity.coefficient as Real,
                boundary: scene.viscosity.boundary as Real,
            },
            surface_tension: match scene.surface_tension.model {
                SurfaceTensionModel::None => 0.0,
                SurfaceTensionModel::Akinci => scene.surface_tension.coefficient as Real,
            },
            pressure,
            turbulence,
            time_step: TimeStep {
                cfl_factor: sv.cfl_factor,
                dt_min: sv.dt_min,
                dt_max: scene.dt_max(),
                fixed: sv.dt,
            },
            domain: d.domain,
            max_speed: d.max_speed,
            max_compression: sv.max_compression,
            shifting: (sv.shifting > 0.0)
                .then(|| crate::sim::shifting::Shifting::new(sv.shifting, &d.kernel, 2.0 * r)),
            max_density_ratio: sv.max_density_ratio,
            leak_guard: sv.leak_guard,
            leak_depth: d.leak_depth,
        }
    }
}
