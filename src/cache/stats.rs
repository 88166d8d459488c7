//! `stats.csv`: one row per output frame.
//!
//! Columns (a contract for other tools; new columns are only ever appended):
//! `frame,time,steps,particles,avg_density_error,max_density_error,pressure_iterations,
//! kinetic_energy,wall_seconds,removed_particles,max_pressure_iterations,dt_min,dt_max,max_speed,
//! inside_solids,leak_corrections,emitted_particles,sunk_particles,rotational_energy,
//! potential_energy,total_energy,vorticity_mean,vorticity_p99,divergence_iterations,
//! refinement_work,force_work,pressure_work`
//!
//! * `time` (s) of the frame; `steps` taken since the previous frame; `particles` in the frame.
//! * density errors: measured compression (rho - rho0)/rho0 after each step of the frame, as
//!   fractions (0.001 = 0.1 %): the mean over the steps of the particle average, and the maximum
//!   over steps and particles. Frame 0 reports the initial state.
//! * `pressure_iterations`: mean pressure (IISPH, or DFSPH density) iterations per step;
//!   `max_pressure_iterations` the largest; `divergence_iterations` the mean DFSPH divergence
//!   iterations per step (0 under IISPH).
//! * `kinetic_energy` (J) at the frame; `wall_seconds` spent computing the frame (not
//!   reproducible, unlike every other column); `removed_particles` removed so far for leaving the
//!   domain; `dt_min`, `dt_max` (s) over the frame's steps; `max_speed` (m/s) at the frame.
//! * `inside_solids`: fluid particles that have leaked into a solid at the frame: behind its
//!   boundary particle layer (1.2 r behind the declared surface for the default kernel), where
//!   the boundary no longer pushes them out; 0 in a run without leaks. `leak_corrections`: particles the
//!   leak guard has put back out of solids so far (`solver.leak_guard`; a measure of how often
//!   the boundary alone would have leaked). `emitted_particles`, `sunk_particles`: particles
//!   added by nozzles and deleted by sinks so far.
//! * energies (J) at the frame: `rotational_energy` sum 1/2 I |Omega|^2 with I = m (2r)^2 / 6,
//!   Omega the micropolar particle spin under that model, otherwise the fluid's angular velocity
//!   omega/2 on a particle of the simulation's spacing (a diagnostic: that motion is part of the
//!   linear kinetic energy already); `potential_energy` sum -m g . x (zero at the world origin);
//!   `total_energy` = kinetic + potential, plus rotational under micropolar SPH only, where the
//!   spin is a degree of freedom of its own; `vorticity_mean` and `vorticity_p99` (1/s): the mean and the 99th
//!   percentile of |omega| over the particles.
//! * the energy budget of the frame's steps (J, summed over them; negative where a stage removes
//!   energy), each the change of the kinetic energy sum 1/2 m |v|^2 through one stage of a step
//!   (`crate::sim::StageWork`): `refinement_work` the turbulence refinement's velocity
//!   correction (0 without it), `force_work` the non-pressure forces (gravity, viscosity, surface
//!   tension, micropolar or confinement forces), `pressure_work` the pressure projection (with
//!   DFSPH also its divergence solve; particles a nozzle guides are set to its velocity there
//!   too). Their sum is the frame's kinetic energy change, apart from
//!   particles emitted, sunk or removed and the leak guard's corrections.

/// The header line of `solids.csv`: one row per moving solid (scripted or free) per frame.
/// `solid` is the index of its `[[boundary]]` entry; the pose maps the solid's rest placement
/// (as declared in the scene) to the world: x_world = R(q) x_rest + t, with t (m) and the unit
/// quaternion q = (qx, qy, qz, qw). In Blender: set the object's origin at the world origin,
/// rotation mode quaternion (w, x, y, z) = (qw, qx, qy, qz), location = t.
pub const SOLIDS_HEADER: &str = "frame,time,solid,tx,ty,tz,qx,qy,qz,qw";

/// The header line of `stats.csv`.
pub const HEADER: &str = "frame,time,steps,particles,avg_density_error,max_density_error,pressure_iterations,kinetic_energy,wall_seconds,removed_particles,max_pressure_iterations,dt_min,dt_max,max_speed,inside_solids,leak_corrections,emitted_particles,sunk_particles,rotational_energy,potential_energy,total_energy,vorticity_mean,vorticity_p99,divergence_iterations,refinement_work,force_work,pressure_work";

/// One row of `stats.csv`.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct FrameStats {
    /// Frame number.
    pub frame: u64,
    /// Simulated time (s).
    pub time: f64,
    /// Steps in this frame.
    pub steps: u64,
    /// Fluid particles.
    pub particles: u64,
    /// Mean measured average compression (fraction).
    pub avg_density_error: f64,
    /// Maximum measured compression (fraction).
    pub max_density_error: f64,
    /// Mean pressure iterations per step.
    pub pressure_iterations: f64,
    /// Kinetic energy (J).
    pub kinetic_energy: f64,
    /// Wall time of the frame (s).
    pub wall_seconds: f64,
    /// Particles removed so far.
    pub removed_particles: u64,
    /// Most pressure iterations in one step.
    pub max_pressure_iterations: u32,
    /// Smallest step (s).
    pub dt_min: f64,
    /// Largest step (s).
    pub dt_max: f64,
    /// Largest speed at the frame (m/s).
    pub max_speed: f64,
    /// Fluid particles inside solids at the frame.
    pub inside_solids: u64,
    /// Leak-guard corrections so far.
    pub leak_corrections: u64,
    /// Particles emitted so far.
    pub emitted_particles: u64,
    /// Particles deleted by sinks so far.
    pub sunk_particles: u64,
    /// Energies and vorticity statistics at the frame.
    pub energy: crate::sim::diagnostics::FrameEnergy,
    /// Mean DFSPH divergence iterations per step.
    pub divergence_iterations: f64,
    /// Kinetic energy each stage added over the frame's steps (J).
    pub work: crate::sim::StageWork,
}

impl FrameStats {
    /// The CSV line (without newline).
    pub fn to_csv(&self) -> String {
        format!(
            "{},{:.9},{},{},{:.6e},{:.6e},{:.3},{:.9e},{:.4},{},{},{:.6e},{:.6e},{:.6e},{},{},{},{},{:.9e},{:.9e},{:.9e},{:.6e},{:.6e},{:.3},{:.9e},{:.9e},{:.9e}",
            self.frame,
            self.time,
            self.steps,
            self.particles,
            self.avg_density_error,
            self.max_density_error,
            self.pressure_iterations,
            self.kinetic_energy,
            self.wall_seconds,
            self.removed_particles,
            self.max_pressure_iterations,
            self.dt_min,
            self.dt_max,
            self.max_speed,
            self.inside_solids,
            self.leak_corrections,
            self.emitted_particles,
            self.sunk_particles,
            self.energy.rotational,
            self.energy.potential,
            self.energy.total(self.kinetic_energy),
            self.energy.vorticity_mean,
            self.energy.vorticity_p99,
            self.divergence_iterations,
            self.work.refinement,
            self.work.forces,
            self.work.pressure
        )
    }
}

/// Frame number of a data line of `stats.csv`, if it has one.
pub fn frame_of_line(line: &str) -> Option<u64> {
    line.split(',').next()?.trim().parse().ok()
}
