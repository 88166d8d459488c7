//! The scene file: TOML, SI units (m, s, kg/m^3), world Z-up like Blender.
//!
//! Every field, its unit and its default are documented here and in `scenes/README.md`.
//! Unknown fields are errors. [`load`] parses and validates a file and reports errors with the
//! file, line and field; [`Scene::to_toml`] writes the scene as run (all defaults filled in).

mod assets;
mod load;
mod validate;

pub use assets::{asset_path, AssetError, Assets, LoadError, Loaded};
pub use load::{load, parse, revalidate, SceneError};

use serde::{Deserialize, Serialize};

/// A complete simulation scene.
#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Scene {
    /// Free-form name shown in logs. Default: the file stem.
    #[serde(default)]
    pub name: String,
    /// Particle radius r (m). Fluid is seeded on a cubic lattice of spacing 2r. Required.
    pub particle_radius: f64,
    /// Rest density rho0 (kg/m^3). Default 1000 (water).
    #[serde(default = "defaults::rest_density")]
    pub rest_density: f64,
    /// Gravitational acceleration (m/s^2), Z-up. Default [0, 0, -9.81].
    #[serde(default = "defaults::gravity")]
    pub gravity: [f64; 3],
    /// Kernel support radius as a multiple of the particle radius. Default 4. Wider supports keep
    /// decaying vortices much better (a Taylor-Green vortex with the pressure solve converged
    /// keeps 0.021 of its energy after 1 s at 4, 0.087 at 5 and 0.140 at 5.5, analytic 0.139;
    /// docs/study.md), with 2 (at 5) to 2.6 (at 5.5) times the neighbours and 1.3 to 1.9 times
    /// the cost per step.
    #[serde(default = "defaults::support_factor")]
    pub support_factor: f64,
    /// Output and duration.
    pub output: Output,
    /// Region outside which particles are removed (and counted). Default: the bounding box of all
    /// fluid and boundary geometry, enlarged by 10 support radii on every side.
    #[serde(default)]
    pub domain: Option<Aabb>,
    /// Fluid viscosity.
    #[serde(default)]
    pub viscosity: Viscosity,
    /// Pressure solver.
    #[serde(default)]
    pub solver: Solver,
    /// Turbulence model.
    #[serde(default)]
    pub turbulence: Turbulence,
    /// Surface tension. Default: off.
    #[serde(default)]
    pub surface_tension: SurfaceTension,
    /// Fluid volumes seeded at t = 0.
    #[serde(default)]
    pub fluid: Vec<FluidBlock>,
    /// A velocity field added to every seeded fluid particle at t = 0 (validation flows).
    /// Default: none.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub initial_velocity: Option<InitialVelocity>,
    /// Solid boundaries (static or scripted), sampled into Akinci boundary particles.
    #[serde(default)]
    pub boundary: Vec<Boundary>,
    /// Inflow nozzles that inject fluid during the run.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub emitter: Vec<Emitter>,
    /// Outflow regions: fluid particles entering them are deleted.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub sink: Vec<Sink>,
    /// Folder that relative asset paths (`path` of mesh and VDB entries) are resolved against:
    /// the scene file's folder. Not part of the file.
    #[serde(skip)]
    pub base_dir: std::path::PathBuf,
}

/// Output frame rate and duration.
#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Output {
    /// Output frames per second (1/s). Frame 0 is the initial state. Default 30.
    #[serde(default = "defaults::fps")]
    pub fps: f64,
    /// Simulated end time (s). Required.
    pub end_time: f64,
}

/// Axis-aligned box (m).
#[derive(Clone, Copy, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Aabb {
    /// Minimum corner (m).
    pub min: [f64; 3],
    /// Maximum corner (m).
    pub max: [f64; 3],
}

/// Viscosity model.
#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
#[serde(default, deny_unknown_fields)]
pub struct Viscosity {
    /// `"artificial"`: Monaghan's artificial viscosity in its Laplacian form (the "standard"
    /// viscosity of SPlisHSPlasH), coefficient = kinematic viscosity nu (m^2/s);
    /// `"xsph"`: XSPH velocity smoothing, coefficient = epsilon (dimensionless, 0..1);
    /// `"none"`. Default `"artificial"`.
    pub model: ViscosityModel,
    /// Coefficient of the chosen model (see `model`). Default 0.01.
    pub coefficient: f64,
    /// Friction against boundaries: kinematic viscosity (m^2/s) of the fluid-boundary term
    /// (artificial-viscosity form with Akinci volumes). Default 0 (free slip).
    pub boundary: f64,
}

/// Viscosity models.
#[derive(Clone, Copy, Debug, Deserialize, Serialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum ViscosityModel {
    /// No viscosity.
    None,
    /// Monaghan 2005 artificial viscosity, Laplacian form with kinematic nu.
    Artificial,
    /// XSPH velocity smoothing.
    Xsph,
}

impl Default for Viscosity {
    fn default() -> Self {
        Self {
            model: ViscosityModel::Artificial,
            coefficient: 0.01,
            boundary: 0.0,
        }
    }
}

/// Surface tension between fluid particles.
#[derive(Clone, Debug, Default, Deserialize, Serialize, PartialEq)]
#[serde(default, deny_unknown_fields)]
pub struct SurfaceTension {
    /// `"none"` or `"akinci"` (cohesion and curvature forces of Akinci et al. 2013). Default
    /// `"none"`.
    pub model: SurfaceTensionModel,
    /// Coefficient gamma of Akinci et al. 2013 (the paper's unit-free convention; 0.1 to 1
    /// looks like water at centimetre resolution). Default 0.
    pub coefficient: f64,
}

/// Surface tension models.
#[derive(Clone, Copy, Debug, Default, Deserialize, Serialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum SurfaceTensionModel {
    /// No surface tension.
    #[default]
    None,
    /// Akinci, Akinci and Teschner 2013.
    Akinci,
}

/// Whether a value is zero (the scene leaves such optional coefficients out when it is recorded).
fn is_zero(v: &f64) -> bool {
    *v == 0.0
}

/// Pressure solver parameters (IISPH, Ihmsen et al. 2014).
#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
#[serde(default, deny_unknown_fields)]
pub struct Solver {
    /// Pressure solver: `"iisph"` (Ihmsen et al. 2014) or `"dfsph"` (Bender & Koschier 2017,
    /// density and divergence solvers). Default `"iisph"`.
    pub kind: SolverKind,
    /// Convergence: the average compression (rho* - rho0)/rho0 over **all** fluid particles must
    /// fall below this fraction. Default 0.001 (0.1 %).
    pub max_avg_density_error: f64,
    /// Convergence also requires the largest predicted compression of any single particle to fall
    /// below this fraction, so that impacts do not hide behind a small average. Default 0.01
    /// (1 %); 0 disables the test (average only, as in the IISPH paper).
    pub peak_density_error: f64,
    /// Impact guard: the largest **measured** compression of any particle after a step (at the
    /// new positions, fraction of rho0). A step that exceeds it is taken again from its start
    /// with half the time step, up to four times (dt/16) and never below `dt_min`. The pressure
    /// solve bounds the compression it predicts (`peak_density_error`); at impacts the real one
    /// can be several times larger, because the prediction is linear in the particle motion.
    /// Default 0 (off); it must exceed `peak_density_error` and `max_avg_density_error`.
    pub max_compression: f64,
    /// Particle shifting coefficient A (dimensionless): after each step every fluid particle
    /// moves down the concentration gradient by -D grad C with D = min(A d |v| dt, D_max)
    /// (Skillen et al. 2013; D_max from the lattice stability of the shift, `sim::shifting`).
    /// It keeps the particles evenly arranged, which keeps vortices that plain IISPH turns into
    /// particle noise (docs/study.md). Typical values 1-8 (4 measured in docs/study.md); 0 turns
    /// it off. Default 0 (off). Left out of the scene as recorded when 0, so that caches and
    /// checkpoints written before the field existed keep their scene fingerprint and resume.
    #[serde(skip_serializing_if = "is_zero")]
    pub shifting: f64,
    /// Minimum pressure iterations per step. Default 2.
    pub min_iterations: u32,
    /// Maximum pressure iterations per step. Default 100.
    pub max_iterations: u32,
    /// DFSPH only: tolerance of the divergence solver on the mean density change per step
    /// (fraction of rho0); 0 switches the divergence solver off. Default 0.001 (0.1 %, the
    /// SPlisHSPlasH default `maxErrorV`).
    pub divergence_tolerance: f64,
    /// Relaxed Jacobi factor omega (IISPH). Default 0.5.
    pub omega: f64,
    /// CFL factor lambda: dt = lambda * 2r / max|v|. Default 0.4.
    pub cfl_factor: f64,
    /// Smallest adaptive time step (s). Default 1e-5.
    pub dt_min: f64,
    /// Largest adaptive time step (s). Default: sqrt(0.004 r / |g|), the step in which gravity
    /// alone moves a particle by 0.1 % of its diameter (2.0 ms at r = 1 cm), so that a resting
    /// column stays at rest (the measurement behind it is in BENCHMARKS.md).
    pub dt_max: Option<f64>,
    /// Fixed time step (s); when set, CFL is off. Steps are shortened evenly so that they land on
    /// every output frame. Default: unset (adaptive CFL step).
    pub dt: Option<f64>,
    /// Instability guard: a particle faster than this (m/s) stops the run. Default: 0, meaning
    /// 20 sqrt(2 |g| L) + 20 v0 + 10 m/s, with L the domain diagonal and v0 the largest initial
    /// fluid, solid or jet speed.
    pub max_speed: f64,
    /// Instability guard: a density above this multiple of rho0 stops the run. Default 1.5.
    pub max_density_ratio: f64,
    /// Leak guard: after each step a fluid particle that has leaked into a solid (its centre
    /// behind the solid's boundary particle layer, less than a support radius deep) is moved
    /// back out along the surface normal, to half a particle radius in front of the surface,
    /// and its velocity into the solid (relative to the solid) is removed. Every such
    /// correction is counted in `stats.csv` (`leak_corrections`). Default true.
    pub leak_guard: bool,
}

/// Pressure solvers.
#[derive(Clone, Copy, Debug, Deserialize, Serialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum SolverKind {
    /// Implicit incompressible SPH (Ihmsen et al. 2014).
    Iisph,
    /// Divergence-free SPH (Bender & Koschier 2017).
    Dfsph,
}

impl Default for Solver {
    fn default() -> Self {
        Self {
            kind: SolverKind::Iisph,
            max_avg_density_error: 0.001,
            peak_density_error: 0.01,
            max_compression: 0.0,
            shifting: 0.0,
            min_iterations: 2,
            max_iterations: 100,
            divergence_tolerance: 0.001,
            omega: 0.5,
            cfl_factor: 0.4,
            dt_min: 1e-5,
            dt_max: None,
            dt: None,
            max_speed: 0.0,
            max_density_ratio: 1.5,
            leak_guard: true,
        }
    }
}

/// Turbulence model.
#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
#[serde(default, deny_unknown_fields)]
pub struct Turbulence {
    /// `"none"`, `"rankine"` (Wang et al. 2020), `"micropolar"` (Bender et al. 2017/2018) or
    /// `"vorticity_confinement"` (Macklin & Mueller 2013, vortex-strengthening sign). Default
    /// `"none"`.
    pub model: TurbulenceModel,
    /// Viscous-core control beta (0..1): the core radius is r_c = beta r_c*, where r_c* is the
    /// radius at which the refinement's peak lattice feedback gain is 1 (computed at start-up for
    /// the kernel and support factor in use; 0.899 r at the default support). The peak gain,
    /// the fraction of a step's dissipation given back at the most restored wavelength, is
    /// beta^2. Default 0.6, the value the paper uses throughout.
    pub beta: f64,
    /// How the core radius is chosen: `"lattice"`, r_c = beta r_c*, independent of the time
    /// step; `"oseen"`, Eq. (11) as a cap, r_c = beta min(sqrt(4 alpha nu dt), r_c*). Default
    /// `"lattice"`.
    pub core: CoreRadius,
    /// How the dissipated vorticity is turned into velocity: `"sum"`, the Rankine sum of Eq. 15
    /// over the kernel support (the paper's); `"potential"`, the cores' far fields superposed,
    /// dv = curl psi with -lap psi = dOmega, which also restores long waves and keeps back the
    /// loss of `physical_nu` (docs/study.md, "A non-local induction"). Default `"sum"`.
    #[serde(skip_serializing_if = "Induction::is_sum")]
    pub induction: Induction,
    /// The part of the fluid's kinematic viscosity (m^2/s) that is physical: its loss is not
    /// restored by `induction = "potential"`, the rest (the artificial viscosity that keeps
    /// the flow stable) is. Default: the fluid's `viscosity.coefficient` under the artificial
    /// viscosity (nothing of it restored), 0 otherwise. A river of water sets 1e-6.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub physical_nu: Option<f64>,
    /// Steps between the Rankine refinement's give-backs (1..=64): the dissipated vorticity is
    /// measured every step, and the velocity it induces is added on every `interval`-th step.
    /// Under the Rankine sum the losses are summed per particle and the refinement's own pair
    /// pass (the gather) runs 1/`interval` as often (docs/study.md, "The refinement every k-th
    /// step"); under `induction = "potential"` psi is still relaxed every step, and the
    /// potentials of the steps in between are summed per particle, so the curl of psi and the
    /// refined vorticity are taken 1/`interval` as often (docs/study.md, "The potential
    /// induction every k-th step"). Both under the same lattice
    /// bound. Default ([`Turbulence::give_back_interval`]): 3 for either induction, which
    /// measured the Taylor-Green closures and the wake vorticity of every step at a smaller
    /// extra cost; 1 (every step, Algorithm 1 as written) is a choice.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub interval: Option<u32>,
    /// Oseen parameter alpha, Eq. (10); used by `core = "oseen"`. Default 1.25643 (solves
    /// e^a = 1 + 2a).
    pub alpha: f64,
    /// Kinematic viscosity nu (m^2/s) of Eq. (11); used by `core = "oseen"`. Default: the fluid's
    /// own (`viscosity.coefficient` of the artificial viscosity).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub nu: Option<f64>,
    /// Vorticity confinement coefficient epsilon (m/s): a = epsilon (N x omega). Used by
    /// `model = "vorticity_confinement"` only. Default 0.05.
    pub epsilon: f64,
    /// Micropolar transfer coefficient nu_t (m^2/s) between the flow's vorticity and the
    /// particles' own angular velocity. Used by `model = "micropolar"` only. Default 0.1 (the
    /// value of SPlisHSPlasH's example scenes; its class default is 0.01).
    pub nu_t: f64,
    /// Micropolar inverse micro-inertia 1/Theta (1/m^2). Default 0.5 (SPlisHSPlasH).
    pub inverse_inertia: f64,
    /// Micropolar angular viscosity zeta (m^2), smoothing the angular velocity field. Default
    /// 0.1 (SPlisHSPlasH).
    pub zeta: f64,
}

/// A velocity field given to the fluid at t = 0, on top of each block's own `velocity`.
#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum InitialVelocity {
    /// Taylor-Green vortices in the x-y plane, one per square cell of side `cell`:
    /// u = U sin(k (x - x0)) cos(k (y - y0)), v = -U cos(k (x - x0)) sin(k (y - y0)), w = 0,
    /// k = pi / cell. Cell walls (x - x0 and y - y0 multiples of `cell`) are streamlines, so a
    /// container whose sides lie on them holds whole vortices. Its kinetic energy decays as
    /// exp(-4 nu k^2 t) under viscosity nu.
    TaylorGreen {
        /// Peak speed U (m/s).
        speed: f64,
        /// Cell side (m): half the wavelength.
        cell: f64,
        /// Cell corner (x0, y0, z0) (m). Default [0, 0, 0].
        #[serde(default)]
        origin: [f64; 3],
    },
}

impl InitialVelocity {
    /// The field's velocity (m/s) at `x` (m).
    pub fn at(&self, x: [f64; 3]) -> [f64; 3] {
        match self {
            InitialVelocity::TaylorGreen {
                speed,
                cell,
                origin,
            } => {
                let k = std::f64::consts::PI / cell;
                let (sx, cx) = (k * (x[0] - origin[0])).sin_cos();
                let (sy, cy) = (k * (x[1] - origin[1])).sin_cos();
                [speed * sx * cy, -speed * cx * sy, 0.0]
            }
        }
    }
}

/// Turbulence models.
#[derive(Clone, Copy, Debug, Deserialize, Serialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum TurbulenceModel {
    /// Plain SPH.
    None,
    /// Rankine vortex refinement (Wang et al. 2020).
    Rankine,
    /// Vorticity confinement (Macklin & Mueller 2013).
    VorticityConfinement,
    /// Micropolar SPH (Bender et al. 2017/2018).
    Micropolar,
}

/// How the Rankine refinement chooses its core radius.
#[derive(Clone, Copy, Debug, Default, Deserialize, Serialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum CoreRadius {
    /// r_c = beta r_c*: the peak lattice gain is beta^2 at any time step.
    #[default]
    Lattice,
    /// r_c = beta min(sqrt(4 alpha nu dt), r_c*): Eq. (11), capped at the lattice bound.
    Oseen,
}

/// How the Rankine refinement turns the dissipated vorticity into velocity.
#[derive(Clone, Copy, Debug, Default, Deserialize, Serialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum Induction {
    /// dv_i = sum_j 1/2 min(1, r_c^2 / r^2) dOmega_j x x_ij over the kernel support (Eq. 15).
    #[default]
    Sum,
    /// dv = curl psi with -lap psi = dOmega (the Biot-Savart superposition of the cores).
    Potential,
}

impl Induction {
    /// Whether this is the default Rankine sum (left out of the serialised scene, so that the
    /// fingerprint of a scene that does not use the potential is unchanged).
    pub fn is_sum(&self) -> bool {
        *self == Induction::Sum
    }
}

/// The Rankine refinement's give-back interval (steps) when the scene sets none: every 3rd
/// step (docs/study.md, "The refinement every k-th step"; the default of the Rankine sum since
/// 2026-12-24 and of the potential induction since 2026-12-25, before that every step).
pub const DEFAULT_INTERVAL: u32 = 3;

impl Turbulence {
    /// Steps between the refinement's give-backs: `interval` as set, else [`DEFAULT_INTERVAL`]
    /// for the Rankine refinement (either induction) and 1 for the other models (which have no
    /// give-back to space out).
    pub fn give_back_interval(&self) -> u32 {
        match self.interval {
            Some(k) => k,
            None if self.model == TurbulenceModel::Rankine => DEFAULT_INTERVAL,
            None => 1,
        }
    }
}

impl Default for Turbulence {
    fn default() -> Self {
        Self {
            model: TurbulenceModel::None,
            beta: 0.6,
            core: CoreRadius::default(),
            induction: Induction::default(),
            physical_nu: None,
            interval: None,
            alpha: 1.25643,
            nu: None,
            epsilon: 0.05,
            nu_t: 0.1,
            inverse_inertia: 0.5,
            zeta: 0.1,
        }
    }
}

/// A fluid volume, seeded on a cubic lattice of spacing 2r aligned to its minimum corner. Lattice
/// sites closer than r to a solid surface (or inside a solid) are dropped.
#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
#[serde(tag = "shape", rename_all = "snake_case")]
pub enum FluidBlock {
    /// Axis-aligned box of fluid.
    Box(FluidBox),
    /// Ball of fluid.
    Sphere(FluidSphere),
    /// The inside of a closed OBJ mesh.
    Mesh(FluidMesh),
}

/// Placement of a mesh or VDB asset: scale, then rotation, then translation.
#[derive(Clone, Copy, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Transform {
    /// Uniform scale factor (dimensionless). Default 1.
    #[serde(default = "defaults::one")]
    pub scale: f64,
    /// Rotation as Euler angles X, Y, Z in degrees, applied in that order (Blender's XYZ Euler).
    /// Default [0, 0, 0].
    #[serde(default)]
    pub rotation: [f64; 3],
    /// Translation (m). Default [0, 0, 0].
    #[serde(default)]
    pub translation: [f64; 3],
}

impl Default for Transform {
    fn default() -> Self {
        Self {
            scale: 1.0,
            rotation: [0.0; 3],
            translation: [0.0; 3],
        }
    }
}

/// `shape = "mesh"` fluid block: lattice sites inside a closed, triangulated OBJ mesh.
#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct FluidMesh {
    /// OBJ file, relative to the scene file's folder (or absolute). Its units are metres.
    pub path: String,
    /// Placement of the mesh. Default: identity.
    #[serde(default)]
    pub transform: Transform,
    /// Initial velocity (m/s). Default [0, 0, 0].
    #[serde(default)]
    pub velocity: [f64; 3],
}

/// `shape = "box"` fluid block.
#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct FluidBox {
    /// Minimum corner (m).
    pub min: [f64; 3],
    /// Maximum corner (m).
    pub max: [f64; 3],
    /// Initial velocity (m/s). Default [0, 0, 0].
    #[serde(default)]
    pub velocity: [f64; 3],
}

/// `shape = "sphere"` fluid block.
#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct FluidSphere {
    /// Centre (m).
    pub center: [f64; 3],
    /// Radius (m).
    pub radius: f64,
    /// Initial velocity (m/s). Default [0, 0, 0].
    #[serde(default)]
    pub velocity: [f64; 3],
}

/// A static solid. Its surface is sampled with boundary particles (spacing 2r) placed slightly
/// behind the surface, so that fluid seeded flush against it starts at rest density.
#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
#[serde(tag = "shape", rename_all = "snake_case")]
pub enum Boundary {
    /// Closed box whose **inside** holds the fluid (a tank).
    Container(Container),
    /// Solid axis-aligned box obstacle.
    Box(SolidBox),
    /// Solid ball obstacle.
    Sphere(SolidSphere),
    /// Solid capped cylinder obstacle.
    Cylinder(SolidCylinder),
    /// One-sided square plate: solid behind `normal`.
    Plane(SolidPlane),
    /// Solid half ball (a dome on its flat face).
    Hemisphere(SolidHemisphere),
    /// Solid bounded by a closed, triangulated OBJ mesh.
    Mesh(SolidMeshFile),
    /// Solid inside the zero level set of an OpenVDB float level-set grid.
    Vdb(SolidVdb),
}

// Every shape carries its own `motion` (and, where a solid can float, `density`) field:
// serde cannot combine a shared flattened table with `deny_unknown_fields`, and unknown
// fields must stay errors.
impl Boundary {
    /// The density of a free, two-way coupled solid (kg/m^3): the fluid's pressure pushes it,
    /// gravity pulls it, and it collides with the static and scripted solids. `None` for static
    /// and scripted solids.
    pub fn density(&self) -> Option<f64> {
        match self {
            Boundary::Container(_) | Boundary::Plane(_) => None,
            Boundary::Box(b) => b.density,
            Boundary::Sphere(b) => b.density,
            Boundary::Cylinder(b) => b.density,
            Boundary::Hemisphere(b) => b.density,
            Boundary::Mesh(b) => b.density,
            Boundary::Vdb(b) => b.density,
        }
    }

    /// The scripted motion of the solid (empty: static).
    pub fn motion(&self) -> &[MotionSegment] {
        match self {
            Boundary::Container(b) => &b.motion,
            Boundary::Box(b) => &b.motion,
            Boundary::Sphere(b) => &b.motion,
            Boundary::Cylinder(b) => &b.motion,
            Boundary::Plane(b) => &b.motion,
            Boundary::Hemisphere(b) => &b.motion,
            Boundary::Mesh(b) => &b.motion,
            Boundary::Vdb(b) => &b.motion,
        }
    }
}

/// `shape = "hemisphere"` obstacle: the half of a ball on the `axis` side of its centre.
#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct SolidHemisphere {
    /// Centre of the flat face (m).
    pub center: [f64; 3],
    /// Radius (m).
    pub radius: f64,
    /// Direction from the flat face to the top of the dome (normalised on load). Default [0, 0, 1].
    #[serde(default = "defaults::z_axis")]
    pub axis: [f64; 3],
    /// Scripted motion (see [`MotionSegment`]). Default: none.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub motion: Vec<MotionSegment>,
    /// Density of a free solid (kg/m^3, see [`Boundary::density`]). Default: unset.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub density: Option<f64>,
}

/// `shape = "mesh"` obstacle: a closed, triangulated OBJ mesh (shells wound inwards are
/// flipped on load).
#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct SolidMeshFile {
    /// OBJ file, relative to the scene file's folder (or absolute). Its units are metres.
    pub path: String,
    /// Placement of the mesh. Default: identity.
    #[serde(default)]
    pub transform: Transform,
    /// Scripted motion (see [`MotionSegment`]). Default: none.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub motion: Vec<MotionSegment>,
    /// Density of a free solid (kg/m^3, see [`Boundary::density`]). Default: unset.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub density: Option<f64>,
}

/// `shape = "vdb"` obstacle: an OpenVDB float level set (negative inside), e.g. exported from
/// Blender or Houdini. Half-float, vector and rotated (affine) grids are refused.
#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct SolidVdb {
    /// `.vdb` file, relative to the scene file's folder (or absolute).
    pub path: String,
    /// Name of the grid to use. Default: the file's only grid (a file with several grids needs
    /// the name).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub grid: Option<String>,
    /// Placement of the level set. Default: identity.
    #[serde(default)]
    pub transform: Transform,
    /// Scripted motion (see [`MotionSegment`]). Default: none.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub motion: Vec<MotionSegment>,
    /// Density of a free solid (kg/m^3, see [`Boundary::density`]). Default: unset.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub density: Option<f64>,
}

/// One segment of a solid's scripted (kinematic) motion. Segments are applied in the order
/// listed, each to the pose the previous ones produced; outside its time window a segment holds
/// its start (before) or end (after) displacement. The fluid does not push the solid back.
#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum MotionSegment {
    /// Translation d(tau) = v tau + a tau^2 / 2 for tau = t - start in [0, stop - start].
    Translate {
        /// Initial velocity v (m/s). Default [0, 0, 0].
        #[serde(default)]
        velocity: [f64; 3],
        /// Constant acceleration a (m/s^2), e.g. [0, 0, -9.81] for a block falling at gravity.
        /// Default [0, 0, 0].
        #[serde(default)]
        acceleration: [f64; 3],
        /// Start time (s). Default 0.
        #[serde(default)]
        start: f64,
        /// End time (s). Default: never.
        #[serde(default, skip_serializing_if = "Option::is_none")]
        stop: Option<f64>,
        /// Stop once the solid has travelled this far from where the segment started (m), e.g.
        /// the height of a falling block above the floor. Default: no limit.
        #[serde(default, skip_serializing_if = "Option::is_none")]
        distance: Option<f64>,
    },
    /// Rotation at constant angular velocity omega (rad/s; direction = axis, right-hand rule, so
    /// clockwise seen from above is negative z).
    Rotate {
        /// Angular velocity (rad/s), world axes.
        angular_velocity: [f64; 3],
        /// Fixed world point the solid turns about (m). Default: the solid's own centre (the
        /// centre of its bounding box at rest, carried along by earlier segments).
        #[serde(default, skip_serializing_if = "Option::is_none")]
        pivot: Option<[f64; 3]>,
        /// Start time (s). Default 0.
        #[serde(default)]
        start: f64,
        /// End time (s). Default: never.
        #[serde(default, skip_serializing_if = "Option::is_none")]
        stop: Option<f64>,
    },
    /// Keyframed translation and rotation (about the solid's own centre), interpolated smoothly:
    /// Catmull-Rom splines for the translation, spherical linear interpolation with the same
    /// timing for the rotation. Before the first key the first pose holds, after the last key the
    /// last one.
    Keyframes {
        /// Keys in increasing time (at least two).
        keys: Vec<Keyframe>,
    },
}

/// One key of a keyframed motion.
#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Keyframe {
    /// Time of the key (s).
    pub time: f64,
    /// Displacement from the rest placement (m). Default [0, 0, 0].
    #[serde(default)]
    pub translation: [f64; 3],
    /// Rotation from the rest placement, Euler X, Y, Z in degrees (Blender's XYZ Euler).
    /// Default [0, 0, 0].
    #[serde(default)]
    pub rotation: [f64; 3],
}

/// An inflow nozzle. Fluid leaves the nozzle plane along `direction` in lattice layers; the
/// particles within two layers of the plane move with the nozzle velocity, so that the jet keeps
/// its rate against the pressure in front of it. Sites already occupied by fluid are skipped.
#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
#[serde(tag = "shape", rename_all = "snake_case")]
pub enum Emitter {
    /// Rectangular nozzle.
    Rectangle(RectangleNozzle),
    /// Circular nozzle.
    Circle(CircleNozzle),
}

/// `shape = "rectangle"` emitter.
#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct RectangleNozzle {
    /// Centre of the nozzle plane (m).
    pub center: [f64; 3],
    /// Direction of the jet (normalised on load).
    pub direction: [f64; 3],
    /// Extent across the jet (m): `width` along the horizontal axis perpendicular to
    /// `direction` (x when the jet is vertical), `height` along the remaining axis.
    pub width: f64,
    /// See `width` (m).
    pub height: f64,
    /// Jet speed (m/s).
    pub speed: f64,
    /// Start time (s). Default 0.
    #[serde(default)]
    pub start: f64,
    /// End time (s). Default: never.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub stop: Option<f64>,
}

/// `shape = "circle"` emitter.
#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct CircleNozzle {
    /// Centre of the nozzle (m).
    pub center: [f64; 3],
    /// Direction of the jet (normalised on load).
    pub direction: [f64; 3],
    /// Nozzle radius (m).
    pub radius: f64,
    /// Jet speed (m/s).
    pub speed: f64,
    /// Start time (s). Default 0.
    #[serde(default)]
    pub start: f64,
    /// End time (s). Default: never.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub stop: Option<f64>,
}

/// An outflow region: fluid particles inside it are deleted (counted in `sunk_particles`).
#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
#[serde(tag = "shape", rename_all = "snake_case")]
pub enum Sink {
    /// Axis-aligned box.
    Box(Aabb),
}

/// `shape = "container"`: the fluid lives inside `min..max` (inner wall surfaces, m).
#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Container {
    /// Inner minimum corner (m).
    pub min: [f64; 3],
    /// Inner maximum corner (m).
    pub max: [f64; 3],
    /// Scripted motion (see [`MotionSegment`]). Default: none.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub motion: Vec<MotionSegment>,
}

/// `shape = "box"` obstacle.
#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct SolidBox {
    /// Minimum corner (m).
    pub min: [f64; 3],
    /// Maximum corner (m).
    pub max: [f64; 3],
    /// Scripted motion (see [`MotionSegment`]). Default: none.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub motion: Vec<MotionSegment>,
    /// Density of a free solid (kg/m^3, see [`Boundary::density`]). Default: unset.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub density: Option<f64>,
}

/// `shape = "sphere"` obstacle.
#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct SolidSphere {
    /// Centre (m).
    pub center: [f64; 3],
    /// Radius (m).
    pub radius: f64,
    /// Scripted motion (see [`MotionSegment`]). Default: none.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub motion: Vec<MotionSegment>,
    /// Density of a free solid (kg/m^3, see [`Boundary::density`]). Default: unset.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub density: Option<f64>,
}

/// `shape = "cylinder"` obstacle: a capped cylinder from `base` along `axis`.
#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct SolidCylinder {
    /// Centre of the bottom cap (m).
    pub base: [f64; 3],
    /// Axis direction (normalised on load). Default [0, 0, 1].
    #[serde(default = "defaults::z_axis")]
    pub axis: [f64; 3],
    /// Radius (m).
    pub radius: f64,
    /// Height along the axis (m).
    pub height: f64,
    /// Scripted motion (see [`MotionSegment`]). Default: none.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub motion: Vec<MotionSegment>,
    /// Density of a free solid (kg/m^3, see [`Boundary::density`]). Default: unset.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub density: Option<f64>,
}

/// `shape = "plane"`: a square plate of side `size` centred at `point`, fluid on the `normal` side.
#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct SolidPlane {
    /// A point on the surface, the plate's centre (m).
    pub point: [f64; 3],
    /// Normal pointing into the fluid (normalised on load). Default [0, 0, 1].
    #[serde(default = "defaults::z_axis")]
    pub normal: [f64; 3],
    /// Side length of the square plate (m).
    pub size: f64,
    /// Scripted motion (see [`MotionSegment`]). Default: none.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub motion: Vec<MotionSegment>,
}

impl Scene {
    /// Kernel support radius h = support_factor * r (m).
    pub fn support_radius(&self) -> f64 {
        self.support_factor * self.particle_radius
    }

    /// The largest adaptive step (s): `solver.dt_max` or its default sqrt(0.004 r / |g|)
    /// (5 ms when there is no gravity).
    pub fn dt_max(&self) -> f64 {
        self.solver.dt_max.unwrap_or_else(|| {
            let g = self.gravity.iter().map(|c| c * c).sum::<f64>().sqrt();
            if g > 0.0 {
                (0.004 * self.particle_radius / g).sqrt()
            } else {
                5e-3
            }
        })
    }

    /// Number of the last output frame: frames 0..=last_frame cover 0..=end_time.
    pub fn last_frame(&self) -> u64 {
        (self.output.end_time * self.output.fps + 1e-9).floor() as u64
    }

    /// Simulated time of output frame `frame` (s).
    pub fn frame_time(&self, frame: u64) -> f64 {
        frame as f64 / self.output.fps
    }

    /// The scene at `factor` times its resolution: the particle radius divided by `factor`
    /// (about factor^3 times the particles) and explicit time steps with it, so that the CFL
    /// number stays the same. Previews use factor 1; the paper's particle counts need 2 to 4.
    pub fn with_resolution(mut self, factor: f64) -> Self {
        self.particle_radius /= factor;
        if let Some(dt) = &mut self.solver.dt {
            *dt /= factor;
        }
        if let Some(dt) = &mut self.solver.dt_max {
            *dt /= factor;
        }
        self
    }

    /// A scene with particle radius `particle_radius` (m) that runs until `end_time` (s), every
    /// other setting at its default and no fluid or solid yet: the starting point for a scene
    /// built in code (validate it with [`revalidate`] before simulating).
    pub fn new(particle_radius: f64, end_time: f64) -> Self {
        Self {
            name: String::new(),
            particle_radius,
            rest_density: defaults::rest_density(),
            gravity: defaults::gravity(),
            support_factor: defaults::support_factor(),
            output: Output {
                fps: defaults::fps(),
                end_time,
            },
            domain: None,
            viscosity: Viscosity::default(),
            solver: Solver::default(),
            turbulence: Turbulence::default(),
            surface_tension: SurfaceTension::default(),
            fluid: Vec::new(),
            initial_velocity: None,
            boundary: Vec::new(),
            emitter: Vec::new(),
            sink: Vec::new(),
            base_dir: std::path::PathBuf::from("."),
        }
    }

    /// The asset files the scene reads (meshes and level sets): each `path` as written in the
    /// scene, and resolved against the scene's folder.
    pub fn asset_paths(&self) -> Vec<(String, std::path::PathBuf)> {
        let resolve = |p: &str| asset_path(&self.base_dir, p);
        let mut out: Vec<(String, std::path::PathBuf)> = Vec::new();
        for f in &self.fluid {
            if let FluidBlock::Mesh(m) = f {
                out.push((m.path.clone(), resolve(&m.path)));
            }
        }
        for b in &self.boundary {
            match b {
                Boundary::Mesh(m) => out.push((m.path.clone(), resolve(&m.path))),
                Boundary::Vdb(v) => out.push((v.path.clone(), resolve(&v.path))),
                _ => {}
            }
        }
        out.sort();
        out.dedup();
        out
    }

    /// The scene as TOML, every default written out.
    pub fn to_toml(&self) -> String {
        toml::to_string(self).expect("a validated scene serialises")
    }
}

/// Default values, one function each (serde needs functions).
mod defaults {
    pub fn rest_density() -> f64 {
        1000.0
    }
    pub fn gravity() -> [f64; 3] {
        [0.0, 0.0, -9.81]
    }
    pub fn support_factor() -> f64 {
        4.0
    }
    pub fn fps() -> f64 {
        30.0
    }
    pub fn one() -> f64 {
        1.0
    }
    pub fn z_axis() -> [f64; 3] {
        [0.0, 0.0, 1.0]
    }
}
