//! The simulation: a [`World`] built from a [`Scene`](crate::scene::Scene) and advanced by [`World::step`], which reads
//! like Algorithm 1 of Wang et al. 2020 with IISPH as the pressure solver.

pub mod budget;
pub mod diagnostics;
pub mod emitters;
pub mod params;
pub mod particles;
pub mod pressure;
pub mod reduce;
pub mod seed;
mod setup;
pub mod shifting;
pub mod solids;
pub mod surface_tension;
pub mod turbulence;
pub mod view;
pub mod viscosity;

use crate::primitives::neighbors::{self, Grid, NeighborList};
use crate::scene::{Sink, ViscosityModel};
use crate::{vec3, Real, Vec3};
use emitters::Nozzle;
pub use params::{Params, Pressure, TimeStep, Turbulence, Viscosity};
use particles::Fluid;
use pressure::dfsph::Dfsph;
use pressure::iisph::Iisph;
use pressure::SolveStats;
use rayon::prelude::*;
use solids::bodies::Bodies;
use solids::boundary::BoundaryModel;
use solids::rigid;
use std::time::{Duration, Instant};
use turbulence::rankine::potential::{BoundarySums, FluidSums};
use turbulence::rankine::RefineReport;
use view::StateView;

/// Neighbour lists of the fluid particles, built once per step and shared by every pass.
#[derive(Clone, Debug, Default)]
pub struct Neighborhood {
    /// Fluid neighbours of each fluid particle (self excluded).
    pub fluid: NeighborList,
    /// Boundary neighbours of each fluid particle.
    pub boundary: NeighborList,
}

/// The scene cannot be turned into a simulation.
#[derive(Debug, thiserror::Error)]
pub enum BuildError {
    /// A mesh or VDB file could not be read.
    #[error(transparent)]
    Asset(#[from] crate::scene::AssetError),
    /// A solid's mesh cannot be used.
    #[error("{entry}: {cause}")]
    Solid {
        /// Scene entry, e.g. `boundary[2]`.
        entry: String,
        /// Why.
        #[source]
        cause: solids::geometry::GeometryError,
    },
    /// A solid or a fluid mesh is unusable at this resolution.
    #[error("{entry}: {message}")]
    Geometry {
        /// Scene entry, e.g. `boundary[2]`.
        entry: String,
        /// What is wrong, naming the file, and the fix.
        message: String,
    },
    /// The run would need more memory than the machine has.
    #[error("{scene}: {message}")]
    Memory {
        /// Scene name.
        scene: String,
        /// The estimate, the memory available and what to change.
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
    /// How many times the step was taken again with half the time step because its measured
    /// compression exceeded `solver.max_compression`.
    pub retakes: u32,
    /// Kinetic energy each stage of the step added to the fluid (J; negative: removed).
    pub work: StageWork,
}

/// The change of the fluid's kinetic energy sum_i 1/2 m |v_i|^2 through each stage of one step
/// (J; negative where the stage removes energy). Over a step they add up to the kinetic energy
/// change, except for what happens between the stages' velocity updates: particles emitted,
/// sunk or removed, and the leak guard's corrections.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct StageWork {
    /// The turbulence refinement's velocity correction (Algorithm 1, line 6; zero without it).
    pub refinement: f64,
    /// The non-pressure forces of line 8: gravity, viscosity, surface tension, micropolar or
    /// confinement forces.
    pub forces: f64,
    /// The pressure projection of line 9 with the update of line 10 (with DFSPH also its
    /// divergence solve; nozzle-guided particles set to the nozzle velocity count here too).
    pub pressure: f64,
}

impl std::ops::AddAssign for StageWork {
    fn add_assign(&mut self, o: Self) {
        self.refinement += o.refinement;
        self.forces += o.forces;
        self.pressure += o.pressure;
    }
}

/// Wall time spent per stage, accumulated over the run.
#[derive(Clone, Copy, Debug, Default)]
pub struct StageTimes {
    /// Removal of escaped particles, z-order sort, neighbour lists, densities (under IISPH with
    /// the Rankine refinement or vorticity confinement also the vorticity, summed in the same
    /// pass).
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
    /// Stable particle ids.
    pub id: &'a [u32],
    /// The simulation's domain box (m): particles leaving it are removed.
    pub domain: ([f64; 3], [f64; 3]),
}

/// Most halvings of one step by the impact guard (`solver.max_compression`): dt / 16.
pub const MAX_RETAKES: u32 = 4;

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
    /// The potential induction's pair sums of the current lists (empty without it), summed in
    /// pass 2 of the neighbour build.
    potential_sums: (Vec<FluidSums>, Vec<BoundarySums>),
    neighbors_fresh: bool,
    vorticity_fresh: bool,
    density_error: (f64, f64),
    /// The fluid fills a container whose volume nothing changes (`pressure::fills_container`):
    /// the pressure solve then targets the mean density (`pressure::target_density`).
    sealed: bool,
    last_refinement: RefineReport,
    iisph: Iisph,
    dfsph: Dfsph,
    times: StageTimes,
}

impl World {
    /// One time step of at most `max_dt` seconds. With the impact guard on
    /// (`solver.max_compression`), a step whose measured compression exceeds it is taken again
    /// from its start, restored bit for bit, with half the time step, up to [`MAX_RETAKES`]
    /// times and never below `solver.dt_min` (a step still above the limit then is kept, with a
    /// warning). The guard acts on the measured compression only: an instability guard that
    /// trips stops the run as without it.
    ///
    /// The step runs on a worker of the current rayon pool (the global one when called from
    /// outside any pool): called from another thread, it is handed to the pool once, instead of
    /// each of its parallel loops being handed over and waited for (BENCHMARKS.md, 2026-12-24,
    /// "The step loop on a worker of the thread pool").
    pub fn step(&mut self, max_dt: f64) -> Result<StepReport, Unstable> {
        rayon::scope(|_| self.step_on_pool(max_dt))
    }

    /// [`World::step`], on a worker of the pool.
    fn step_on_pool(&mut self, max_dt: f64) -> Result<StepReport, Unstable> {
        let limit = self.params.max_compression;
        if limit <= 0.0 {
            return self.advance(max_dt);
        }
        let start = self.state.clone();
        let mut report = self.advance(max_dt)?;
        while report.max_density_error > limit
            && report.retakes < MAX_RETAKES
            && 0.5 * report.dt >= self.params.time_step.dt_min
        {
            let half = 0.5 * report.dt;
            let retakes = report.retakes + 1;
            self.restore(start.clone())?;
            report = self.advance(half)?;
            report.retakes = retakes;
        }
        if report.max_density_error > limit {
            log::warn!(
                "t {:.6} s: the impact guard kept a step with {:.2} % measured compression (limit {:.2} %) after {} retakes at dt {:.3e} s",
                self.state.time,
                100.0 * report.max_density_error,
                100.0 * limit,
                report.retakes,
                report.dt
            );
        }
        Ok(report)
    }

    /// One time step of at most `max_dt` seconds (Algorithm 1 of Wang et al. 2020).
    fn advance(&mut self, max_dt: f64) -> Result<StepReport, Unstable> {
        self.update_neighborhood()?; // neighbours and densities at x^n (normally kept from the last step)
        let dt = self.time_step(max_dt);
        let mut energy = self.stage_energy();
        let divergence = self.make_divergence_free(dt as Real); // DFSPH only: div v^n = 0
        let work_divergence = energy.next_if(self.dfsph_active(), &self.state.fluid.v);
        self.refine_turbulence(dt as Real); // lines 1-6: omega^n, dOmega, r_c, dv, v^n += dv
        let work_refinement = energy.next_if(self.gives_back(), &self.state.fluid.v);
        let v_adv = self.advect(dt as Real); // line 8: gravity, viscosity, surface tension (and micropolar or confinement; with the refinement, the refined vorticity of line 6 for the next step)
        let work_forces = energy.next_if(true, &v_adv);
        let solve = self.project(&v_adv, dt as Real); // line 9: IISPH or DFSPH pressure projection
        self.integrate(&v_adv, dt)?; // line 10: v^{n+1}, x^{n+1} (jets keep the nozzle velocity)
        let work = StageWork {
            refinement: work_refinement,
            forces: work_forces,
            pressure: work_divergence + energy.next_if(true, &self.state.fluid.v),
        };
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
            retakes: 0,
            work,
        })
    }

    /// The kinetic energy of the fluid at the start of a step, for [`StageWork`].
    fn stage_energy(&self) -> diagnostics::EnergyTrace {
        diagnostics::EnergyTrace::new(self.params.mass, &self.state.fluid.v)
    }

    /// Whether the step runs DFSPH's divergence solve.
    fn dfsph_active(&self) -> bool {
        matches!(self.params.pressure, Pressure::Dfsph(_))
    }

    /// Whether the step runs the Rankine refinement.
    fn refines(&self) -> bool {
        self.params.turbulence.rankine().is_some()
    }

    /// Whether this step's refinement may change the velocity: the Rankine refinement on a step
    /// that gives back ([`turbulence::rankine::Rankine::refines_at`], either induction).
    /// Between give-backs the velocity is left as it was.
    fn gives_back(&self) -> bool {
        self.params
            .turbulence
            .rankine()
            .is_some_and(|r| r.refines_at(self.state.steps))
    }

    /// Removes escaped particles, sorts in z-order, builds the neighbour lists and densities
    /// rho_i = m (W(0) + sum_j W_ij) + sum_b Psi_b W_ib (kg/m^3). Does nothing when they are
    /// current.
    fn update_neighborhood(&mut self) -> Result<(), Unstable> {
        if self.neighbors_fresh {
            return Ok(());
        }
        let t = Instant::now();
        // The new lists are built into the allocations of the stale ones (never both at once:
        // they are most of the memory), which also spares the kernel from mapping and zeroing
        // fresh pages for them every step.
        let stale = std::mem::take(&mut self.nb);
        let h = self.params.kernel.support();
        // With the Rankine refinement or vorticity confinement, the models that read the
        // vorticity of the step's start, the curl sum of Eq. (6) rides along in pass 2. Not
        // under DFSPH: its divergence solve changes the velocities before the models read the
        // vorticity, which is then summed anew from them.
        let curl_now = (self.refines() || self.params.turbulence.confinement().is_some())
            && !self.dfsph_active();
        self.remove_escaped();
        let fluid = &mut self.state.fluid;
        let grid = {
            let (perm, keys) = neighbors::z_order_keyed(&fluid.x, h);
            if perm.par_iter().enumerate().any(|(k, &p)| p as usize != k) {
                fluid.permute(&perm);
            }
            // The keys and the permutation go before the lists, the stage's memory peak.
            Grid::from_sorted_keys(&fluid.x, &keys, h)
        };
        let k = &self.params.kernel;
        let velocities = curl_now.then_some(fluid.v.as_slice());
        // The passes that smooth with W read it from the list instead of evaluating it per pair.
        let kernel_values = self.params.turbulence.micropolar().is_some()
            || self.params.viscosity.model == ViscosityModel::Xsph;
        // The potential induction's sums over the pairs ride in pass 2 as well: they read the
        // last step's psi and refined vorticity, which no stage changes before the refinement.
        let rankine = self.params.turbulence.rankine().filter(|r| r.beta > 0.0);
        let potential = rankine.and_then(|r| r.potential);
        // On a give-back step the sums also take the curl of the potential it adds: psi itself
        // with `interval` 1, else the potentials summed since the last give-back.
        let curl_of = rankine.filter(|r| r.refines_at(self.state.steps)).map(|r| {
            if r.interval == 1 {
                fluid.psi.as_slice()
            } else {
                fluid.pending.as_slice()
            }
        });
        let fluid_pairs = potential.map(|p| p.fluid_pairs(&fluid.psi, curl_of, &fluid.omega_prev));
        let boundary_pairs =
            potential.map(|p| p.boundary_pairs(&self.boundary.psi, self.params.rho0));
        let (fluid_list, w_fluid, curl, fluid_sums) = neighbors::rebuild(
            stale.fluid,
            k,
            &fluid.x,
            &grid,
            &fluid.x,
            &grid,
            true,
            None,
            velocities,
            kernel_values,
            fluid_pairs.as_ref(),
        );
        let (boundary_list, w_boundary, _, boundary_sums) = neighbors::rebuild(
            stale.boundary,
            k,
            &fluid.x,
            &grid,
            &self.boundary.x,
            &self.boundary.grid,
            false,
            Some(&self.boundary.psi),
            None,
            false,
            boundary_pairs.as_ref(),
        );
        self.potential_sums = (fluid_sums, boundary_sums);
        self.nb = Neighborhood {
            fluid: fluid_list,
            boundary: boundary_list,
        };
        let (m, w0) = (self.params.mass, k.w_zero());
        self.rho = w_fluid
            .par_iter()
            .zip(&w_boundary)
            .map(|(&wf, &wb)| m * (w0 + wf) + wb)
            .collect();
        self.neighbors_fresh = true;
        self.vorticity_fresh = !curl.is_empty();
        if self.vorticity_fresh {
            self.omega = curl
                .par_iter()
                .zip(&self.rho)
                .map(|(&c, &rho)| c * (m / rho))
                .collect();
        }
        self.density_error = diagnostics::density_error(&self.rho, self.params.rho0);
        self.times.neighbors += t.elapsed();
        self.check_density()
    }

    /// Removes the particles that left the domain or entered a sink (counted as removed and
    /// sunk).
    fn remove_escaped(&mut self) {
        let domain = self.params.domain;
        let sinks = &self.sinks;
        let fate: Vec<u8> = self
            .state
            .fluid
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
            self.state.fluid.retain(&keep);
        }
    }

    /// The instability guard on density: stops when a particle's density exceeds
    /// `solver.max_density_ratio` rho0.
    fn check_density(&self) -> Result<(), Unstable> {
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
        let TimeStep {
            cfl_factor: cfl,
            dt_min,
            dt_max,
            fixed,
        } = self.params.time_step;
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
        let Viscosity {
            model,
            coefficient: coeff,
            boundary: nu_b,
        } = self.params.viscosity;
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

    /// Algorithm 1, lines 1-6 (only when the scene enables the Rankine refinement; with its
    /// `interval` k > 1 the velocity is corrected on every k-th step only).
    fn refine_turbulence(&mut self, dt: Real) {
        let Some(rankine) = self.params.turbulence.rankine() else {
            return;
        };
        self.update_vorticity();
        let t = Instant::now();
        let s = &mut self.state;
        let report = match &rankine.potential {
            None => rankine.refine(
                &s.fluid.x,
                &mut s.fluid.v,
                &self.omega,
                &s.fluid.omega_prev,
                s.has_omega_prev,
                &mut s.fluid.pending,
                rankine.refines_at(s.steps),
                &self.nb,
                dt,
            ),
            Some(potential) => {
                let (fluid_sums, boundary_sums) = &self.potential_sums;
                rankine.refine_potential(
                    potential,
                    &mut s.fluid.v,
                    &mut s.fluid.psi,
                    &mut s.fluid.pending,
                    rankine.refines_at(s.steps),
                    &self.omega,
                    &s.fluid.omega_prev,
                    s.has_omega_prev,
                    self.params.mass,
                    &self.rho,
                    fluid_sums,
                    boundary_sums,
                    dt,
                )
            }
        };
        self.last_refinement = report;
        s.has_omega_prev = true;
        self.vorticity_fresh = false;
        self.times.turbulence += t.elapsed();
    }

    /// DFSPH's divergence solve on the velocity at the start of the step (Bender & Koschier
    /// 2017, Alg. 2); nothing under IISPH.
    fn make_divergence_free(&mut self, dt: Real) -> SolveStats {
        let Pressure::Dfsph(prm) = self.params.pressure else {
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

    /// Advected velocity v^adv = v + dt (g + a_turbulence + a_surface_tension + a_viscosity)
    /// (Algorithm 1, line 8).
    fn advect(&mut self, dt: Real) -> Vec<Vec3> {
        if self.params.turbulence.confinement().is_some() {
            self.update_vorticity();
        }
        let t = Instant::now();
        let p = &self.params;
        let mut acc = vec![p.gravity; self.state.fluid.len()];
        self.add_confinement(&mut acc);
        let (p, f) = (&self.params, &self.state.fluid);
        if p.surface_tension > 0.0 {
            surface_tension::akinci(
                p.surface_tension,
                p.kernel.support(),
                p.rho0,
                p.mass,
                &f.x,
                &self.rho,
                &self.nb,
                &mut acc,
            );
        }
        self.add_viscosity(&mut acc, dt);
        let (p, f) = (&self.params, &self.state.fluid);
        // XSPH advects with the smoothed velocity.
        let smoothed = (p.viscosity.model == ViscosityModel::Xsph).then(|| {
            let nu = p.viscosity.coefficient;
            viscosity::xsph(nu, p.mass, &f.v, &self.rho, &self.nb)
        });
        let v = smoothed.as_deref().unwrap_or(&f.v);
        let v_adv = v.par_iter().zip(&acc).map(|(&v, &a)| v + a * dt).collect();
        self.times.advection += t.elapsed();
        v_adv
    }

    /// Vorticity confinement's acceleration into `acc` (m/s^2); nothing for the other models.
    fn add_confinement(&self, acc: &mut [Vec3]) {
        let p = &self.params;
        if let Some(epsilon) = p.turbulence.confinement() {
            turbulence::confinement::accelerate(
                epsilon,
                p.mass,
                &self.omega,
                &self.rho,
                &self.nb,
                acc,
            );
        }
    }

    /// The artificial-viscosity pass (fluid and boundary friction) into `acc` (m/s^2). With the
    /// Rankine refinement the pass also sums the refined vorticity, the curl of the refined
    /// velocity (Eq. 6), which becomes the next step's previous state. Under micropolar SPH the
    /// same loop over each particle's pairs adds the spin exchange's acceleration (before the
    /// viscous one) and advances the angular velocities by `dt` (s): the two read the same pairs.
    fn add_viscosity(&mut self, acc: &mut [Vec3], dt: Real) {
        let p = &self.params;
        let Viscosity {
            model,
            coefficient,
            boundary: nu_b,
        } = p.viscosity;
        // XSPH keeps only the boundary friction of the artificial-viscosity pass.
        let nu = if model == ViscosityModel::Artificial {
            coefficient
        } else {
            0.0
        };
        let (h, mass) = (p.kernel.support(), p.mass);
        if let Some(mp) = p.turbulence.micropolar() {
            let f = &mut self.state.fluid;
            let volume = view::volumes(mass, &self.rho);
            let state = StateView {
                mass,
                x: &f.x,
                v: &f.v,
                rho: &self.rho,
                volume: &volume,
                nb: &self.nb,
                bnd: &self.boundary,
            };
            let pass = viscosity::Artificial::new(nu, nu_b, h, state);
            let exchange = mp.exchange(state, &f.spin, dt);
            let spin: Vec<Vec3> = acc
                .par_iter_mut()
                .enumerate()
                .with_min_len(256)
                .map(|(i, a)| {
                    let (linear, spin, viscous) = exchange.at(i, &pass);
                    *a += linear;
                    *a += viscous;
                    spin
                })
                .collect();
            f.spin = spin;
            return;
        }
        // A step that gives nothing back (`turbulence.interval` k > 1, between give-backs) leaves
        // v^n as it was: its refined vorticity is then omega^n, which the step already holds
        // (Eq. 6 of the same velocities), and the pass skips the curl sum.
        let refined_here = self.gives_back();
        if self.refines() && !refined_here {
            self.state.fluid.omega_prev.clone_from(&self.omega);
        }
        let mut refined = refined_here.then(|| std::mem::take(&mut self.state.fluid.omega_prev));
        let f = &self.state.fluid;
        viscosity::artificial(
            nu,
            nu_b,
            h,
            mass,
            &f.x,
            &f.v,
            &self.rho,
            &self.nb,
            &self.boundary,
            acc,
            refined.as_deref_mut(),
        );
        if let Some(w) = refined {
            self.state.fluid.omega_prev = w;
        }
    }

    /// Pressure solve (Algorithm 1, line 9): IISPH, or DFSPH's density solver.
    fn project(&mut self, v_adv: &[Vec3], dt: Real) -> SolveStats {
        let t = Instant::now();
        // Fluid that left the domain leaves a void: the container is no longer full.
        let sealed = self.sealed && self.state.removed == 0;
        let target = pressure::target_density(&self.rho, self.params.rho0, sealed);
        let stats = match self.params.pressure {
            Pressure::Iisph(prm) => self.iisph.solve(
                &prm,
                &self.nb,
                &self.boundary,
                &self.rho,
                v_adv,
                &mut self.state.fluid.p,
                dt,
                target,
            ),
            Pressure::Dfsph(prm) => self.dfsph.solve_density(
                &prm,
                &self.nb,
                &self.boundary,
                &self.rho,
                v_adv,
                &mut self.state.fluid.p,
                dt,
                target,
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
        let a_p = match self.params.pressure {
            Pressure::Iisph(_) => &self.iisph.a_p,
            Pressure::Dfsph(_) => &self.dfsph.a_p,
        };
        let f = &mut self.state.fluid;
        let now = self.state.time;
        let jets: Vec<&Nozzle> = self.nozzles.iter().filter(|n| n.active(now)).collect();
        let p = &self.params;
        // Shifting reads the neighbour lists and densities of x^n, which the step still holds.
        let concentration = shifting::Concentration {
            rho: &self.rho,
            mass: p.mass,
            rho0: p.rho0,
            boundary_psi: &self.boundary.psi,
            nb: &self.nb,
        };
        (&mut f.x, &mut f.v)
            .into_par_iter()
            .enumerate()
            .with_min_len(1024)
            .for_each(|(i, (x, v))| {
                let jet = jets.iter().find(|n| n.guides(*x));
                *v = match jet {
                    Some(n) => n.velocity(),
                    None => v_adv[i] + a_p[i] * dt,
                };
                *x += *v * dt;
                // Jets keep the nozzle's path: only free particles are shifted.
                if let (None, Some(s)) = (jet, &p.shifting) {
                    *x += s.displacement(i, v.length(), dt, &concentration);
                }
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
            let limit = self.params.max_speed as f64;
            let spacing = 2.0 * self.params.particle_radius as f64;
            // The projection removes a step's density error within the step, at speeds of about
            // error x spacing / dt: below 2 % x spacing / limit a step is too *short* for it.
            let cause = if dt_s * limit < 0.02 * spacing {
                format!(
                    "the time step ({dt_s:.1e} s) is too small: the pressure solver corrects each step's density error within the step, at speeds of about error x {spacing} m / dt, so a 1 % error already means {:.0} m/s. Use solver.dt of at least {:.1e} s, or leave it unset for the adaptive step",
                    0.01 * spacing / dt_s,
                    0.02 * spacing / limit
                )
            } else {
                "the time step is too large for the flow (lower solver.cfl_factor or solver.dt), or fluid overlaps a solid".to_string()
            };
            return Err(self.unstable(format!(
                "a particle reached {vmax:.1} m/s, above the limit of {limit:.1} m/s (solver.max_speed). Likely cause: {cause}"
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

    /// Energies and vorticity statistics of the current state (vorticity brought up to date
    /// first).
    pub fn frame_energy(&mut self) -> Result<diagnostics::FrameEnergy, Unstable> {
        self.update_neighborhood()?;
        self.update_vorticity();
        // Micropolar particles carry their own angular velocity; under the other models a
        // particle turns with the fluid, at Omega = omega / 2.
        let spin = self
            .params
            .turbulence
            .micropolar()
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
            id: &self.state.fluid.id,
            domain: (self.state.guards.0, self.state.guards.1),
        })
    }

    /// The persistent state, for a checkpoint.
    pub fn state(&self) -> &WorldState {
        &self.state
    }

    /// Continues from a checkpointed state: of the same scene, or of one that differs only in
    /// its `[turbulence]` model (a state of plain IISPH continued under the refinement, as the
    /// paired wake test does; without a previous step's vorticity the refinement's first step
    /// adds nothing).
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

    /// Whether the fluid is sealed in its container, so that the pressure solve targets its mean
    /// density (`pressure::target_density`). Decided once, when the world is built.
    pub fn sealed(&self) -> bool {
        self.sealed
    }

    /// Current densities (kg/m^3).
    pub fn densities(&self) -> &[Real] {
        &self.rho
    }
}

/// Whether `p` lies in the box `min..max` (m).
fn inside(p: Vec3, (min, max): (Vec3, Vec3)) -> bool {
    p.cmpge(min).all() && p.cmple(max).all()
}
