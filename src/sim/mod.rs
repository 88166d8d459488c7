//! The simulation: a [`World`] built from a [`Scene`] and advanced by [`World::step`], which reads
//! like Algorithm 1 of Wang et al. 2020 with IISPH as the pressure solver.

pub mod bodies;
pub mod boundary;
pub mod diagnostics;
pub mod emitters;
pub mod geometry;
pub mod motion;
pub mod particles;
pub mod pressure;
pub mod reduce;
pub mod rigid;
pub mod seed;
pub mod solid_mesh;
pub mod surface_tension;
pub mod turbulence;
pub mod viscosity;

use crate::scene::{
    Assets, FluidBlock, Scene, Sink, SolverKind, TurbulenceModel, ViscosityModel,
};
use crate::{vec3, Real, Vec3};
use bodies::Bodies;
use boundary::BoundaryModel;
use emitters::Nozzle;
use glam::DVec3;
use crate::primitives::kernel::CubicSpline;
use crate::primitives::neighbors::{self, Grid, NeighborList};
use particles::Fluid;
use pressure::dfsph::{Dfsph, DfsphParams};
use pressure::iisph::{Iisph, IisphParams, SolveStats};
use rayon::prelude::*;
use solid_mesh::SolidMesh;
use std::sync::Arc;
use std::time::{Duration, Instant};
use turbulence::micropolar::Micropolar;
use turbulence::rankine::{Rankine, RefineReport};

/// Neighbour lists of the fluid particles, built once per step and shared by every pass.
#[derive(Clone, Debug, Default)]
pub struct Neighborhood {
    /// Fluid neighbours of each fluid particle (self excluded).
    pub fluid: NeighborList,
    /// Boundary neighbours of each fluid particle.
    pub boundary: NeighborList,
}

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
    /// Viscosity model, coefficient and boundary friction nu_b (m^2/s).
    pub viscosity: (ViscosityModel, Real, Real),
    /// Akinci 2013 surface tension coefficient gamma (0: off).
    pub surface_tension: Real,
    /// Vorticity confinement coefficient epsilon (m/s; 0: off).
    pub confinement: Real,
    /// IISPH settings (used when `dfsph` is None).
    pub iisph: IisphParams,
    /// DFSPH settings, when the scene selects `solver.kind = "dfsph"`.
    pub dfsph: Option<DfsphParams>,
    /// CFL factor, smallest and largest step (s), or a fixed step (s).
    pub cfl: (f64, f64, f64, Option<f64>),
    /// Particles leaving this box (m) are removed.
    pub domain: (Vec3, Vec3),
    /// Instability guards: speed (m/s) and density ratio.
    pub max_speed: f64,
    /// Instability guard on rho/rho0.
    pub max_density_ratio: f64,
    /// Whether leaked particles are put back out of solids.
    pub leak_guard: bool,
    /// Depth range (m) behind a solid surface in which a fluid particle has leaked: from the
    /// boundary particle layer (where the boundary stops pushing it out and starts pulling it
    /// in) to one kernel support.
    pub leak_depth: (f64, f64),
    /// Rankine refinement, when the scene asks for it.
    pub rankine: Option<Rankine>,
    /// Micropolar model, when the scene asks for it.
    pub micropolar: Option<Micropolar>,
}

/// The scene cannot be turned into a simulation.
#[derive(Debug, thiserror::Error)]
pub enum BuildError {
    /// A mesh or VDB file could not be read.
    #[error(transparent)]
    Asset(#[from] crate::scene::AssetError),
    /// A mesh or VDB asset is missing or unusable.
    #[error("{entry}: {message}")]
    Geometry {
        /// Scene entry, e.g. `boundary[2]`.
        entry: String,
        /// What is wrong, naming the file, and the fix.
        message: String,
    },
    /// A fluid block produced no particle.
    #[error("fluid[{block}] produced no particles: it is thinner than one particle diameter ({diameter} m) or lies inside a solid. Fix: enlarge it, lower particle_radius, or move it out of the obstacle")]
    EmptyBlock {
        /// Index of the block in the scene.
        block: usize,
        /// 2r (m).
        diameter: f64,
    },
    /// The initial state already violates the density guard.
    #[error("the initial state is rejected: {0}")]
    InitialDensity(Unstable),
    /// Fluid outside the domain.
    #[error("{count} fluid particles are seeded outside the domain {min:?}..{max:?}. Fix: enlarge `domain` or move the fluid blocks inside it")]
    OutsideDomain {
        /// Particles outside.
        count: usize,
        /// Domain minimum (m).
        min: [f64; 3],
        /// Domain maximum (m).
        max: [f64; 3],
    },
}

/// The run became unstable; the state is no longer usable.
#[derive(Clone, Debug, thiserror::Error)]
#[error("simulation unstable at t = {time:.6} s (step {step}): {message}")]
pub struct Unstable {
    /// Simulated time (s).
    pub time: f64,
    /// Step count.
    pub step: u64,
    /// What went wrong and the likely cause.
    pub message: String,
}

/// What one step did.
#[derive(Clone, Copy, Debug, Default)]
pub struct StepReport {
    /// Time step (s).
    pub dt: f64,
    /// Pressure (density) solve statistics.
    pub solve: SolveStats,
    /// DFSPH divergence solve statistics (zero under IISPH).
    pub divergence: SolveStats,
    /// Measured average compression after the step (fraction of rho0).
    pub avg_density_error: f64,
    /// Measured maximum compression after the step (fraction of rho0).
    pub max_density_error: f64,
}

/// Wall time spent per stage, accumulated over the run.
#[derive(Clone, Copy, Debug, Default)]
pub struct StageTimes {
    /// Removal of escaped particles, z-order sort, neighbour lists, densities.
    pub neighbors: Duration,
    /// Vorticity and turbulence refinement.
    pub turbulence: Duration,
    /// Gravity and viscosity (advection).
    pub advection: Duration,
    /// Pressure solve (with DFSPH: density and divergence solves).
    pub pressure: Duration,
    /// Time integration and stability checks.
    pub integration: Duration,
}

/// The persistent state of a run: exactly what a resumed run needs to continue bit for bit.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct WorldState {
    /// Simulated time (s).
    pub time: f64,
    /// Steps taken.
    pub steps: u64,
    /// Particles removed for leaving the domain.
    pub removed: u64,
    /// Particles deleted by sinks.
    pub sunk: u64,
    /// Particles emitted by nozzles.
    pub emitted: u64,
    /// Particles the leak guard has moved back out of solids.
    pub leak_corrections: u64,
    /// Advance of each nozzle's jet since its last layer (m).
    pub nozzle_travel: Vec<f64>,
    /// State of each free (two-way coupled) solid, in `[[boundary]]` order.
    pub rigid: Vec<rigid::RigidState>,
    /// The domain (m) and the speed guard (m/s) the run started with: kept so that a resumed
    /// run with a later end time (which changes their defaults) continues with the same ones.
    pub guards: ([f64; 3], [f64; 3], f64),
    /// Whether `fluid.omega_prev` holds a previous step's vorticity.
    pub has_omega_prev: bool,
    /// Fluid particles.
    pub fluid: Fluid,
}

/// Per-particle fields of the current state, for output.
pub struct FrameFields<'a> {
    /// Positions (m).
    pub x: &'a [Vec3],
    /// Velocities (m/s).
    pub v: &'a [Vec3],
    /// Densities (kg/m^3).
    pub rho: &'a [Real],
    /// Pressures of the last solve (Pa).
    pub p: &'a [Real],
    /// Vorticity curl v (1/s).
    pub omega: &'a [Vec3],
}

/// A running simulation.
pub struct World {
    /// Fixed parameters.
    pub params: Params,
    /// Solid boundary particles.
    pub boundary: BoundaryModel,
    /// The solids: shapes, scripted motions, current poses.
    pub bodies: Bodies,
    nozzles: Vec<Nozzle>,
    sinks: Vec<Sink>,
    state: WorldState,
    nb: Neighborhood,
    rho: Vec<Real>,
    omega: Vec<Vec3>,
    neighbors_fresh: bool,
    vorticity_fresh: bool,
    density_error: (f64, f64),
    last_refinement: RefineReport,
    iisph: Iisph,
    dfsph: Dfsph,
    times: StageTimes,
}

impl World {
    /// [`World::with_assets`] for a scene that reads no mesh or VDB file.
    pub fn new(scene: &Scene) -> Result<Self, BuildError> {
        Self::with_assets(scene, &Assets::default())
    }

    /// Builds the solids and their boundary particles, seeds the fluid and evaluates the initial
    /// densities. Mesh and VDB entries take their triangles from `assets`.
    pub fn with_assets(scene: &Scene, assets: &Assets) -> Result<Self, BuildError> {
        let r = scene.particle_radius;
        let kernel = CubicSpline::new(scene.support_radius() as Real);
        let rho0 = scene.rest_density as Real;
        let spacing = 2.0 * r;
        let h = scene.support_radius();
        let mut bodies = Bodies::new(scene, assets).map_err(|(i, message)| BuildError::Geometry {
            entry: format!("boundary[{i}]"),
            message,
        })?;
        bodies.set_time(0.0);
        let rigid: Vec<rigid::RigidState> =
            bodies.free.iter().flatten().map(|b| b.rest()).collect();
        let calm = boundary::calm_wall_distance(&kernel, spacing);
        let mut boundary =
            BoundaryModel::new(&bodies.shapes, &kernel, spacing, (calm - r).max(0.0), rho0);
        let mut per_body = vec![0usize; bodies.shapes.len()];
        for &k in &boundary.body {
            per_body[k as usize] += 1;
        }
        if let Some(k) = per_body.iter().position(|&n| n == 0) {
            return Err(BuildError::Geometry {
                entry: format!("boundary[{k}]"),
                message: format!("the solid produced no boundary particles at the particle spacing {spacing} m. Fix: enlarge it or lower particle_radius"),
            });
        }
        if bodies.any_moving() {
            boundary.move_to(&bodies, 0.0, h as Real);
        }
        let fluid_meshes = fluid_meshes(scene, assets)?;
        let distance = |x: Vec3| {
            let p = DVec3::new(x.x as f64, x.y as f64, x.z as f64);
            (0..bodies.shapes.len())
                .map(|k| bodies.fluid_distance(k, p))
                .fold(f64::INFINITY, f64::min)
        };
        let (x, v, per_block) = seed::seed(&scene.fluid, &fluid_meshes, &distance, r);
        if let Some(block) = per_block.iter().position(|&n| n == 0) {
            return Err(BuildError::EmptyBlock {
                block,
                diameter: spacing,
            });
        }
        let mut fluid = Fluid::default();
        for (x, mut v) in x.into_iter().zip(v) {
            if let Some(field) = &scene.initial_velocity {
                let p = x.to_array().map(|c| c as f64);
                v += vec3(field.at(p));
            }
            fluid.push(x, v);
        }
        let mass = (scene.rest_density / boundary::lattice_sum(&kernel, spacing)) as Real;

        let nozzles: Vec<Nozzle> = scene.emitter.iter().map(|e| Nozzle::new(e, r)).collect();
        let (dmin, dmax) = scene_bounds(scene, &bodies, &fluid_meshes, &nozzles);
        let domain = match scene.domain {
            Some(d) => (vec3(d.min), vec3(d.max)),
            None => {
                let pad = DVec3::splat(10.0 * scene.support_radius());
                (vec3((dmin - pad).to_array()), vec3((dmax + pad).to_array()))
            }
        };
        let outside = fluid.x.iter().filter(|&&p| !inside(p, domain)).count();
        if outside > 0 {
            return Err(BuildError::OutsideDomain {
                count: outside,
                min: domain.0.to_array().map(|c| c as f64),
                max: domain.1.to_array().map(|c| c as f64),
            });
        }
        let g = DVec3::from_array(scene.gravity).length();
        let diag = (domain.1 - domain.0).length() as f64;
        let v0 = diagnostics::max_speed(&fluid.v)
            .max(bodies.max_speed(scene.output.end_time))
            .max(nozzles.iter().map(Nozzle::speed).fold(0.0, f64::max));
        let sv = &scene.solver;
        let max_speed = if sv.max_speed > 0.0 {
            sv.max_speed
        } else {
            20.0 * (2.0 * g * diag).sqrt() + 20.0 * v0 + 10.0
        };
        let iisph = IisphParams {
            rho0,
            mass,
            tolerance: sv.max_avg_density_error,
            peak_tolerance: sv.peak_density_error,
            min_iterations: sv.min_iterations,
            max_iterations: sv.max_iterations,
            omega: sv.omega as Real,
        };
        let params = Params {
            particle_radius: r as Real,
            kernel,
            rho0,
            mass,
            gravity: vec3(scene.gravity),
            viscosity: (
                scene.viscosity.model,
                scene.viscosity.coefficient as Real,
                scene.viscosity.boundary as Real,
            ),
            confinement: if scene.turbulence.model == TurbulenceModel::VorticityConfinement {
                scene.turbulence.epsilon as Real
            } else {
                0.0
            },
            surface_tension: match scene.surface_tension.model {
                crate::scene::SurfaceTensionModel::None => 0.0,
                crate::scene::SurfaceTensionModel::Akinci => {
                    scene.surface_tension.coefficient as Real
                }
            },
            iisph,
            dfsph: (sv.kind == SolverKind::Dfsph).then_some(DfsphParams {
                density: iisph,
                divergence_tolerance: sv.divergence_tolerance,
            }),
            cfl: (sv.cfl_factor, sv.dt_min, scene.dt_max(), sv.dt),
            domain,
            max_speed,
            max_density_ratio: sv.max_density_ratio,
            leak_guard: sv.leak_guard,
            leak_depth: ((calm - r).max(0.0), h),
            rankine: (scene.turbulence.model == TurbulenceModel::Rankine).then(|| {
                Rankine::new(
                    &scene.turbulence,
                    &kernel,
                    spacing as Real,
                    scene.viscosity.coefficient,
                )
            }),
            micropolar: (scene.turbulence.model == TurbulenceModel::Micropolar).then_some(
                Micropolar {
                    nu_t: scene.turbulence.nu_t as Real,
                    inverse_inertia: scene.turbulence.inverse_inertia as Real,
                    zeta: scene.turbulence.zeta as Real,
                },
            ),
        };
        let mut world = Self {
            params,
            boundary,
            bodies,
            state: WorldState {
                fluid,
                nozzle_travel: vec![0.0; nozzles.len()],
                rigid,
                guards: (
                    domain.0.to_array().map(|c| c as f64),
                    domain.1.to_array().map(|c| c as f64),
                    max_speed,
                ),
                ..Default::default()
            },
            nozzles,
            sinks: scene.sink.clone(),
            nb: Neighborhood::default(),
            rho: Vec::new(),
            omega: Vec::new(),
            neighbors_fresh: false,
            vorticity_fresh: false,
            density_error: (0.0, 0.0),
            last_refinement: RefineReport::default(),
            iisph: Iisph::default(),
            dfsph: Dfsph::default(),
            times: StageTimes::default(),
        };
        world
            .update_neighborhood()
            .map_err(BuildError::InitialDensity)?;
        Ok(world)
    }

    /// One time step of at most `max_dt` seconds (Algorithm 1 of Wang et al. 2020).
    pub fn step(&mut self, max_dt: f64) -> Result<StepReport, Unstable> {
        self.update_neighborhood()?; // neighbours and densities at x^n (normally kept from the last step)
        let dt = self.time_step(max_dt);
        let divergence = self.make_divergence_free(dt as Real); // DFSPH only: div v^n = 0
        self.refine_turbulence(dt as Real); // lines 1-6: omega^n, dOmega, r_c, dv, v^n += dv
        let v_adv = self.advect(dt as Real); // line 8: gravity, viscosity, surface tension (and micropolar or confinement; with the refinement, the refined vorticity of line 6 for the next step)
        let solve = self.project(&v_adv, dt as Real); // line 9: IISPH or DFSPH pressure projection
        self.integrate(&v_adv, dt)?; // line 10: v^{n+1}, x^{n+1} (jets keep the nozzle velocity)
        self.couple_solids(dt); // free solids: fluid pressure, gravity, contacts
        let near = self.near_solids(); // which solids each particle touched at x^n
        self.move_solids(); // scripted and free solids to their pose at t^{n+1}
        self.guard_leaks(&near); // fluid behind a wall goes back in front of it
        self.emit(dt); // nozzles add their layers
        self.update_neighborhood()?; // densities at x^{n+1}: measured error, density guard
        let (avg, max) = self.density_error;
        Ok(StepReport {
            dt,
            solve,
            divergence,
            avg_density_error: avg,
            max_density_error: max,
        })
    }

    /// Removes escaped particles, sorts in z-order, builds the neighbour lists and densities
    /// rho_i = m (W(0) + sum_j W_ij) + sum_b Psi_b W_ib (kg/m^3). Does nothing when they are
    /// current.
    fn update_neighborhood(&mut self) -> Result<(), Unstable> {
        if self.neighbors_fresh {
            return Ok(());
        }
        let t = Instant::now();
        let h = self.params.kernel.support();
        let domain = self.params.domain;
        let fluid = &mut self.state.fluid;
        let sinks = &self.sinks;
        let fate: Vec<u8> = fluid
            .x
            .par_iter()
            .map(|&p| {
                if !inside(p, domain) {
                    1
                } else if sinks.iter().any(|s| emitters::in_sink(s, p)) {
                    2
                } else {
                    0
                }
            })
            .collect();
        if fate.iter().any(|&f| f != 0) {
            self.state.removed += fate.iter().filter(|&&f| f == 1).count() as u64;
            self.state.sunk += fate.iter().filter(|&&f| f == 2).count() as u64;
            let keep: Vec<bool> = fate.iter().map(|&f| f == 0).collect();
            fluid.retain(&keep);
        }
        let perm = neighbors::z_order(&fluid.x, h);
        if perm.iter().enumerate().any(|(k, &p)| p as usize != k) {
            fluid.permute(&perm);
        }
        let grid = Grid::build(&fluid.x, h);
        let k = &self.params.kernel;
        // With the Rankine refinement the curl sum of Eq. (6) rides along in the same pass.
        let velocities = self.params.rankine.map(|_| fluid.v.as_slice());
        let (fluid_list, w_fluid, curl) =
            neighbors::build(k, &fluid.x, &grid, &fluid.x, &grid, true, None, velocities);
        let (boundary_list, w_boundary, _) = neighbors::build(
            k,
            &fluid.x,
            &grid,
            &self.boundary.x,
            &self.boundary.grid,
            false,
            Some(&self.boundary.psi),
            None,
        );
        self.nb = Neighborhood {
            fluid: fluid_list,
            boundary: boundary_list,
        };
        let (m, w0) = (self.params.mass, k.w_zero());
        self.rho = w_fluid
            .iter()
            .zip(&w_boundary)
            .map(|(&wf, &wb)| m * (w0 + wf) + wb)
            .collect();
        self.neighbors_fresh = true;
        self.vorticity_fresh = !curl.is_empty();
        if self.vorticity_fresh {
            self.omega = curl
                .iter()
                .zip(&self.rho)
                .map(|(&c, &rho)| c * (m / rho))
                .collect();
        }
        self.density_error = diagnostics::density_error(&self.rho, self.params.rho0);
        self.times.neighbors += t.elapsed();
        let limit = self.params.max_density_ratio;
        if self.density_error.1 + 1.0 > limit {
            let i = self
                .rho
                .iter()
                .position(|&r| (r / self.params.rho0) as f64 > limit)
                .unwrap_or(0);
            return Err(self.unstable(format!(
                "density {:.3} rho0 at particle {i} ({:?}) exceeds solver.max_density_ratio = {limit}. Likely cause: the time step is too large for the pressure solver (lower solver.cfl_factor, solver.dt_max or solver.dt) or fluid is seeded overlapping a solid",
                self.rho[i] / self.params.rho0,
                self.state.fluid.x[i].to_array()
            )));
        }
        Ok(())
    }

    /// CFL time step dt = lambda 2r / max|v| in [dt_min, dt_max] (or the fixed step), shortened
    /// so that steps land exactly on `max_dt` (the next output frame): when less than two steps
    /// remain they share the remainder evenly.
    fn time_step(&self, max_dt: f64) -> f64 {
        let (cfl, dt_min, dt_max, fixed) = self.params.cfl;
        let dt = fixed.unwrap_or_else(|| {
            // Solids and jets count: nothing may cross a particle diameter in a step.
            let t = self.state.time;
            let jets = self
                .nozzles
                .iter()
                .filter(|n| n.active(t))
                .map(Nozzle::speed);
            let vmax = diagnostics::max_speed(&self.state.fluid.v)
                .max(self.boundary.max_speed)
                .max(jets.fold(0.0, f64::max));
            let cfl_dt = if vmax > 0.0 {
                cfl * 2.0 * self.params.particle_radius as f64 / vmax
            } else {
                dt_max
            };
            cfl_dt.min(self.viscous_dt_limit()).clamp(dt_min, dt_max)
        });
        if max_dt <= dt * (1.0 + 1e-6) {
            max_dt
        } else if max_dt < 2.0 * dt {
            0.5 * max_dt
        } else {
            dt
        }
    }

    /// Explicit viscosity stability limit 0.125 (2r)^2 / nu (s) of the artificial viscosity (and
    /// boundary friction); infinite without viscosity.
    pub fn viscous_dt_limit(&self) -> f64 {
        let (model, coeff, nu_b) = self.params.viscosity;
        let nu = if model == ViscosityModel::Artificial {
            coeff.max(nu_b)
        } else {
            nu_b
        } as f64;
        let d = 2.0 * self.params.particle_radius as f64;
        if nu > 0.0 {
            0.125 * d * d / nu
        } else {
            f64::INFINITY
        }
    }

    /// Vorticity omega = curl v of the current state, Eq. (6).
    fn update_vorticity(&mut self) {
        if !self.vorticity_fresh {
            let t = Instant::now();
            turbulence::vorticity(
                self.params.mass,
                &self.state.fluid.v,
                &self.rho,
                &self.nb,
                &mut self.omega,
            );
            self.vorticity_fresh = true;
            self.times.turbulence += t.elapsed();
        }
    }

    /// Algorithm 1, lines 1-6 (only when the scene enables the Rankine refinement).
    fn refine_turbulence(&mut self, dt: Real) {
        let Some(rankine) = self.params.rankine else {
            return;
        };
        self.update_vorticity();
        let t = Instant::now();
        let s = &mut self.state;
        let report = rankine.refine(
            &s.fluid.x,
            &mut s.fluid.v,
            &self.omega,
            &s.fluid.omega_prev,
            s.has_omega_prev,
            &self.nb,
            dt,
        );
        self.last_refinement = report;
        s.has_omega_prev = true;
        self.vorticity_fresh = false;
        self.times.turbulence += t.elapsed();
    }

    /// DFSPH's divergence solve on the velocity at the start of the step (Bender & Koschier
    /// 2017, Alg. 2); nothing under IISPH.
    fn make_divergence_free(&mut self, dt: Real) -> SolveStats {
        let Some(prm) = self.params.dfsph else {
            return SolveStats::default();
        };
        let t = Instant::now();
        self.dfsph.prepare(&prm, &self.nb, &self.boundary);
        let stats = self.dfsph.solve_divergence(
            &prm,
            &self.nb,
            &self.boundary,
            &mut self.state.fluid.v,
            dt,
        );
        self.vorticity_fresh = false;
        self.times.pressure += t.elapsed();
        stats
    }

    /// Advected velocity v^adv = v + dt (g + a_viscosity + a_surface_tension + a_turbulence)
    /// (Algorithm 1, line 8).
    fn advect(&mut self, dt: Real) -> Vec<Vec3> {
        if self.params.confinement > 0.0 {
            self.update_vorticity();
        }
        let t = Instant::now();
        let p = &self.params;
        let (model, coeff, nu_b) = p.viscosity;
        let mut acc = vec![p.gravity; self.state.fluid.len()];
        let h = p.kernel.support();
        if let Some(mp) = p.micropolar {
            let f = &mut self.state.fluid;
            mp.step(
                &p.kernel,
                p.mass,
                &f.x,
                &f.v,
                &self.rho,
                &self.nb,
                &self.boundary,
                &mut f.spin,
                &mut acc,
                dt,
            );
        }
        // The Rankine refinement's refined vorticity, curl of the refined velocity (Eq. 6),
        // becomes the next step's previous state; the viscosity pass sums it on the way.
        let mut refined = p
            .rankine
            .map(|_| std::mem::take(&mut self.state.fluid.omega_prev));
        let f = &self.state.fluid;
        if p.confinement > 0.0 {
            turbulence::confinement::accelerate(
                p.confinement,
                p.mass,
                &self.omega,
                &self.rho,
                &self.nb,
                &mut acc,
            );
        }
        if p.surface_tension > 0.0 {
            surface_tension::akinci(
                p.surface_tension,
                h,
                p.rho0,
                p.mass,
                &f.x,
                &self.rho,
                &self.nb,
                &mut acc,
            );
        }
        let v_adv = match model {
            ViscosityModel::Xsph => {
                let nu_b_only = nu_b;
                viscosity::artificial(
                    0.0,
                    nu_b_only,
                    h,
                    p.mass,
                    &f.x,
                    &f.v,
                    &self.rho,
                    &self.nb,
                    &self.boundary,
                    &mut acc,
                    refined.as_deref_mut(),
                );
                let vs = viscosity::xsph(coeff, &p.kernel, p.mass, &f.x, &f.v, &self.rho, &self.nb);
                vs.par_iter().zip(&acc).map(|(&v, &a)| v + a * dt).collect()
            }
            ViscosityModel::Artificial | ViscosityModel::None => {
                let nu = if model == ViscosityModel::Artificial {
                    coeff
                } else {
                    0.0
                };
                viscosity::artificial(
                    nu,
                    nu_b,
                    h,
                    p.mass,
                    &f.x,
                    &f.v,
                    &self.rho,
                    &self.nb,
                    &self.boundary,
                    &mut acc,
                    refined.as_deref_mut(),
                );
                f.v.par_iter()
                    .zip(&acc)
                    .map(|(&v, &a)| v + a * dt)
                    .collect()
            }
        };
        if let Some(w) = refined {
            self.state.fluid.omega_prev = w;
        }
        self.times.advection += t.elapsed();
        v_adv
    }

    /// Pressure solve (Algorithm 1, line 9): IISPH, or DFSPH's density solver.
    fn project(&mut self, v_adv: &[Vec3], dt: Real) -> SolveStats {
        let t = Instant::now();
        let stats = match self.params.dfsph {
            None => self.iisph.solve(
                &self.params.iisph,
                &self.nb,
                &self.boundary,
                &self.rho,
                v_adv,
                &mut self.state.fluid.p,
                dt,
            ),
            Some(prm) => self.dfsph.solve_density(
                &prm,
                &self.nb,
                &self.boundary,
                &self.rho,
                v_adv,
                &mut self.state.fluid.p,
                dt,
            ),
        };
        self.times.pressure += t.elapsed();
        stats
    }

    /// Symplectic Euler: v^{n+1} = v^adv + dt a^p, x^{n+1} = x^n + dt v^{n+1} (Algorithm 1, line 10),
    /// then the NaN and speed guards.
    fn integrate(&mut self, v_adv: &[Vec3], dt_s: f64) -> Result<(), Unstable> {
        let t = Instant::now();
        let dt = dt_s as Real;
        let a_p = match self.params.dfsph {
            None => &self.iisph.a_p,
            Some(_) => &self.dfsph.a_p,
        };
        let f = &mut self.state.fluid;
        let now = self.state.time;
        let jets: Vec<&Nozzle> = self.nozzles.iter().filter(|n| n.active(now)).collect();
        (&mut f.x, &mut f.v)
            .into_par_iter()
            .enumerate()
            .with_min_len(1024)
            .for_each(|(i, (x, v))| {
                *v = match jets.iter().find(|n| n.guides(*x)) {
                    Some(n) => n.velocity(),
                    None => v_adv[i] + a_p[i] * dt,
                };
                *x += *v * dt;
            });
        self.state.time += dt_s;
        self.state.steps += 1;
        self.neighbors_fresh = false;
        self.vorticity_fresh = false;
        let bad =
            f.x.par_iter()
                .zip(&f.v)
                .position_first(|(x, v)| !x.is_finite() || !v.is_finite());
        let vmax = diagnostics::max_speed(&f.v);
        self.times.integration += t.elapsed();
        if let Some(i) = bad {
            return Err(self.unstable(format!(
                "particle {i} has a non-finite position or velocity. Likely cause: the time step is too large (lower solver.cfl_factor, solver.dt_max or solver.dt) or the pressure solver did not converge (raise solver.max_iterations)"
            )));
        }
        if vmax > self.params.max_speed {
            return Err(self.unstable(format!(
                "a particle reached {vmax:.1} m/s, above the limit of {:.1} m/s (solver.max_speed). Likely cause: the time step is too large for the flow (lower solver.cfl_factor or solver.dt), or fluid overlaps a solid",
                self.params.max_speed
            )));
        }
        Ok(())
    }

    fn unstable(&self, message: String) -> Unstable {
        Unstable {
            time: self.state.time,
            step: self.state.steps,
            message,
        }
    }

    /// For every fluid particle, the solids of its boundary neighbours as a bit mask (bit k mod
    /// 64 for solid k), from the current neighbour lists.
    fn near_solids(&self) -> Vec<u64> {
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
    fn couple_solids(&mut self, dt: f64) {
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
            &nb.offsets,
            &nb.index,
            &nb.grad,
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
    fn move_solids(&mut self) {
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
    fn guard_leaks(&mut self, near: &[u64]) {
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

    /// Nozzles emit the layers due in the step that just ended (`dt` s).
    fn emit(&mut self, dt: f64) {
        let (t1, r) = (self.state.time, self.params.particle_radius as f64);
        for (k, n) in self.nozzles.iter().enumerate() {
            let new = n.emit(
                t1 - dt,
                t1,
                &mut self.state.nozzle_travel[k],
                &self.state.fluid.x,
                r,
            );
            self.state.emitted += new.len() as u64;
            for x in new {
                self.state.fluid.push(x, n.velocity());
            }
        }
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

    /// Energies and vorticity statistics of the current state (vorticity brought up to date
    /// first).
    pub fn frame_energy(&mut self) -> Result<diagnostics::FrameEnergy, Unstable> {
        self.update_neighborhood()?;
        self.update_vorticity();
        // Micropolar particles carry their own angular velocity; under the other models a
        // particle turns with the fluid, at Omega = omega / 2.
        let spin = self
            .params
            .micropolar
            .map(|_| self.state.fluid.spin.as_slice());
        Ok(diagnostics::frame_energy(
            &self.state.fluid.x,
            &self.omega,
            spin,
            self.params.mass,
            self.params.particle_radius as f64,
            self.params.gravity,
        ))
    }

    /// Index and pose (rest placement -> world) of every moving solid, scripted or free.
    pub fn solid_poses(&self) -> Vec<(usize, glam::DAffine3)> {
        (0..self.bodies.shapes.len())
            .filter(|&k| self.bodies.motions[k].is_some() || self.bodies.is_free(k))
            .map(|k| (k, self.bodies.pose(k)))
            .collect()
    }

    /// Per-particle fields of the current state (neighbours, densities and vorticity brought up
    /// to date first).
    pub fn frame_fields(&mut self) -> Result<FrameFields<'_>, Unstable> {
        self.update_neighborhood()?;
        self.update_vorticity();
        Ok(FrameFields {
            x: &self.state.fluid.x,
            v: &self.state.fluid.v,
            rho: &self.rho,
            p: &self.state.fluid.p,
            omega: &self.omega,
        })
    }

    /// The persistent state, for a checkpoint.
    pub fn state(&self) -> &WorldState {
        &self.state
    }

    /// Continues from a checkpointed state (same scene).
    pub fn restore(&mut self, state: WorldState) -> Result<(), Unstable> {
        let (lo, hi, speed) = state.guards;
        self.params.domain = (vec3(lo), vec3(hi));
        self.params.max_speed = speed;
        self.state = state;
        self.move_solids();
        self.neighbors_fresh = false;
        self.vorticity_fresh = false;
        self.update_neighborhood()
    }

    /// Sets the clock to `t` (s) when it is within rounding of it (used to land exactly on output
    /// frame times).
    pub fn snap_time(&mut self, t: f64) {
        debug_assert!(
            (self.state.time - t).abs() < 1e-6,
            "snap_time is for rounding only"
        );
        self.state.time = t;
    }

    /// Simulated time (s).
    pub fn time(&self) -> f64 {
        self.state.time
    }

    /// Fluid particle count.
    pub fn particle_count(&self) -> usize {
        self.state.fluid.len()
    }

    /// Measured (average, maximum) compression of the current state (fractions of rho0).
    pub fn density_error(&self) -> (f64, f64) {
        self.density_error
    }

    /// Kinetic energy of the fluid (J).
    pub fn kinetic_energy(&self) -> f64 {
        diagnostics::kinetic_energy(&self.state.fluid.v, self.params.mass)
    }

    /// What the Rankine refinement did in the last step (zeros without refinement).
    pub fn last_refinement(&self) -> RefineReport {
        self.last_refinement
    }

    /// Accumulated per-stage wall times.
    pub fn stage_times(&self) -> StageTimes {
        self.times
    }

    /// Current neighbour lists (valid after a step or `frame_fields`).
    pub fn neighborhood(&self) -> &Neighborhood {
        &self.nb
    }

    /// Current densities (kg/m^3).
    pub fn densities(&self) -> &[Real] {
        &self.rho
    }
}

fn inside(p: Vec3, (min, max): (Vec3, Vec3)) -> bool {
    p.cmpge(min).all() && p.cmple(max).all()
}

/// The closed meshes of `shape = "mesh"` fluid blocks, from their loaded files in `assets` (None
/// for the other blocks).
fn fluid_meshes(
    scene: &Scene,
    assets: &Assets,
) -> Result<Vec<Option<Arc<SolidMesh>>>, BuildError> {
    let (r, h) = (scene.particle_radius, scene.support_radius());
    scene
        .fluid
        .iter()
        .enumerate()
        .map(|(i, f)| match f {
            FluidBlock::Mesh(m) => {
                let entry = format!("fluid[{i}]");
                assets
                    .get(&entry)
                    .ok_or_else(geometry::not_loaded)
                    .and_then(|file| {
                        let mesh = (*file.mesh).clone();
                        let s = geometry::solid_mesh(mesh, &m.transform, &file.path, r, h, true)?;
                        let n = s.mesh.signed_volume().abs() / (2.0 * r).powi(3);
                        if n > 5.0e7 {
                            Err(format!("{}: the mesh holds about {n:.2e} particles, more than 50 million. Fix: raise particle_radius or scale the mesh down", file.path.display()))
                        } else {
                            Ok(Some(Arc::new(s)))
                        }
                    })
                    .map_err(|message| BuildError::Geometry { entry, message })
            }
            _ => Ok(None),
        })
        .collect()
}

/// Bounding box of all fluid blocks, solids (over their motion) and nozzles (m).
fn scene_bounds(
    scene: &Scene,
    bodies: &Bodies,
    meshes: &[Option<Arc<SolidMesh>>],
    nozzles: &[Nozzle],
) -> (DVec3, DVec3) {
    let mut lo = DVec3::splat(f64::INFINITY);
    let mut hi = DVec3::splat(f64::NEG_INFINITY);
    let mut add = |(a, b): (DVec3, DVec3)| {
        lo = lo.min(a);
        hi = hi.max(b);
    };
    for (f, m) in scene.fluid.iter().zip(meshes) {
        add(match f {
            FluidBlock::Box(b) => (DVec3::from_array(b.min), DVec3::from_array(b.max)),
            FluidBlock::Sphere(s) => (
                DVec3::from_array(s.center) - s.radius,
                DVec3::from_array(s.center) + s.radius,
            ),
            FluidBlock::Mesh(_) => m.as_ref().expect("loaded").bounds(),
        });
    }
    if !bodies.shapes.is_empty() {
        add(bodies.swept_bounds(scene.output.end_time));
    }
    for n in nozzles {
        add(n.bounds());
    }
    (lo, hi)
}
