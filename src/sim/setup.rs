//! Building a [`World`] from a scene: the solids and their boundary particles, the seeded fluid,
//! the domain and the instability guards, then the parameters and the initial densities.

use crate::primitives::kernel::CubicSpline;
use crate::scene::{Assets, FluidBlock, Scene};
use crate::sim::budget;
use crate::sim::emitters::Nozzle;
use crate::sim::params::{Derived, Params};
use crate::sim::particles::Fluid;
use crate::sim::pressure::{self, dfsph::Dfsph, iisph::Iisph};
use crate::sim::solids::bodies::Bodies;
use crate::sim::solids::boundary::{self, BoundaryModel};
use crate::sim::solids::geometry;
use crate::sim::solids::rigid::RigidState;
use crate::sim::solids::solid_mesh::SolidMesh;
use crate::sim::turbulence::rankine::RefineReport;
use crate::sim::{diagnostics, inside, seed};
use crate::sim::{BuildError, Neighborhood, StageTimes, World, WorldState};
use crate::{vec3, Real, Vec3};
use glam::DVec3;
use std::sync::Arc;

/// The solids of a scene with their boundary particles, placed at t = 0.
struct Solids {
    bodies: Bodies,
    boundary: BoundaryModel,
    rigid: Vec<RigidState>,
}

impl World {
    /// [`World::with_assets`] for a scene that reads no mesh or VDB file.
    pub fn new(scene: &Scene) -> Result<Self, BuildError> {
        Self::with_assets(scene, &Assets::default())
    }

    /// Builds the solids and their boundary particles, seeds the fluid and evaluates the initial
    /// densities. Mesh and VDB entries take their triangles from `assets`.
    pub fn with_assets(scene: &Scene, assets: &Assets) -> Result<Self, BuildError> {
        budget::check(scene, assets)?;
        let r = scene.particle_radius;
        let h = scene.support_radius();
        let kernel = CubicSpline::new(h as Real);
        let calm = boundary::calm_wall_distance(&kernel, 2.0 * r);
        let Solids {
            bodies,
            boundary,
            rigid,
        } = build_solids(scene, assets, &kernel, calm)?;
        let fluid_meshes = fluid_meshes(scene, assets)?;
        let fluid = seed_fluid(scene, &bodies, &fluid_meshes)?;
        let mass = (scene.rest_density / boundary::lattice_sum(&kernel, 2.0 * r)) as Real;
        let nozzles: Vec<Nozzle> = scene.emitter.iter().map(|e| Nozzle::new(e, r)).collect();
        let domain = domain(scene, &bodies, &fluid_meshes, &nozzles, &fluid)?;
        let max_speed = speed_guard(scene, &bodies, &nozzles, &fluid, domain);
        let params = Params::new(
            scene,
            Derived {
                kernel,
                mass,
                domain,
                max_speed,
                leak_depth: ((calm - r).max(0.0), h),
            },
        );
        let state = WorldState {
            fluid,
            nozzle_travel: vec![0.0; nozzles.len()],
            rigid,
            guards: (
                domain.0.to_array().map(|c| c as f64),
                domain.1.to_array().map(|c| c as f64),
                max_speed,
            ),
            ..Default::default()
        };
        let mut world = Self {
            params,
            boundary,
            bodies,
            state,
            nozzles,
            sinks: scene.sink.clone(),
            nb: Neighborhood::default(),
            rho: Vec::new(),
            omega: Vec::new(),
            potential_sums: (Vec::new(), Vec::new()),
            neighbors_fresh: false,
            vorticity_fresh: false,
            density_error: (0.0, 0.0),
            sealed: false,
            last_refinement: RefineReport::default(),
            iisph: Iisph::default(),
            dfsph: Dfsph::default(),
            times: StageTimes::default(),
        };
        world
            .update_neighborhood()
            .map_err(BuildError::InitialDensity)?;
        world.sealed = world.nozzles.is_empty()
            && world.sinks.is_empty()
            && world.state.rigid.is_empty()
            && !world.bodies.any_moving()
            && pressure::fills_container(
                &world.rho,
                world.params.rho0,
                0.5 * boundary::free_surface_deficit(&kernel, 2.0 * r),
            );
        Ok(world)
    }
}

/// The scene's solids, their boundary particles (the Akinci layer at the calm wall distance
/// `calm`, m) and the rest states of the free ones, placed at t = 0.
fn build_solids(
    scene: &Scene,
    assets: &Assets,
    kernel: &CubicSpline,
    calm: f64,
) -> Result<Solids, BuildError> {
    let r = scene.particle_radius;
    let spacing = 2.0 * r;
    let mut bodies = Bodies::new(scene, assets)?;
    bodies.set_time(0.0);
    let rigid: Vec<RigidState> = bodies.free.iter().flatten().map(|b| b.rest()).collect();
    let rho0 = scene.rest_density as Real;
    let mut boundary =
        BoundaryModel::new(&bodies.shapes, kernel, spacing, (calm - r).max(0.0), rho0);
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
        boundary.move_to(&bodies, 0.0, scene.support_radius() as Real);
    }
    Ok(Solids {
        bodies,
        boundary,
        rigid,
    })
}

/// The fluid blocks seeded on the lattice outside the solids, with the scene's initial velocity.
fn seed_fluid(
    scene: &Scene,
    bodies: &Bodies,
    fluid_meshes: &[Option<Arc<SolidMesh>>],
) -> Result<Fluid, BuildError> {
    let r = scene.particle_radius;
    let distance = |x: Vec3| {
        let p = DVec3::new(x.x as f64, x.y as f64, x.z as f64);
        (0..bodies.shapes.len())
            .map(|k| bodies.fluid_distance(k, p))
            .fold(f64::INFINITY, f64::min)
    };
    let (x, v, per_block) = seed::seed(&scene.fluid, fluid_meshes, &distance, r);
    if let Some(block) = per_block.iter().position(|&n| n == 0) {
        return Err(BuildError::EmptyBlock {
            block,
            diameter: 2.0 * r,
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
    Ok(fluid)
}

/// The domain box (m): the scene's, or everything in the scene padded by ten supports. Every
/// seeded particle must lie inside it.
fn domain(
    scene: &Scene,
    bodies: &Bodies,
    fluid_meshes: &[Option<Arc<SolidMesh>>],
    nozzles: &[Nozzle],
    fluid: &Fluid,
) -> Result<(Vec3, Vec3), BuildError> {
    let (dmin, dmax) = scene_bounds(scene, bodies, fluid_meshes, nozzles);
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
    Ok(domain)
}

/// The speed guard (m/s): `solver.max_speed`, or 20 sqrt(2 |g| L) + 20 v0 + 10 m/s with L the
/// domain diagonal and v0 the largest initial fluid, solid or jet speed.
fn speed_guard(
    scene: &Scene,
    bodies: &Bodies,
    nozzles: &[Nozzle],
    fluid: &Fluid,
    domain: (Vec3, Vec3),
) -> f64 {
    let sv = &scene.solver;
    if sv.max_speed > 0.0 {
        return sv.max_speed;
    }
    let g = DVec3::from_array(scene.gravity).length();
    let diag = (domain.1 - domain.0).length() as f64;
    let v0 = diagnostics::max_speed(&fluid.v)
        .max(bodies.max_speed(scene.output.end_time))
        .max(nozzles.iter().map(Nozzle::speed).fold(0.0, f64::max));
    20.0 * (2.0 * g * diag).sqrt() + 20.0 * v0 + 10.0
}

/// The closed meshes of `shape = "mesh"` fluid blocks, from their loaded files in `assets` (None
/// for the other blocks).
fn fluid_meshes(scene: &Scene, assets: &Assets) -> Result<Vec<Option<Arc<SolidMesh>>>, BuildError> {
    let (r, h) = (scene.particle_radius, scene.support_radius());
    scene
        .fluid
        .iter()
        .enumerate()
        .map(|(i, f)| match f {
            FluidBlock::Mesh(m) => {
                let entry = format!("fluid[{i}]");
                let solid = |cause| BuildError::Solid {
                    entry: entry.clone(),
                    cause,
                };
                let file = assets.get(&entry);
                let s = geometry::solid_mesh(file, &m.transform, r, h, true).map_err(solid)?;
                let n = s.mesh.signed_volume().abs() / (2.0 * r).powi(3);
                if n > 5.0e7 {
                    let path = file.map(|f| f.path.display().to_string()).unwrap_or_default();
                    return Err(BuildError::Geometry {
                        entry,
                        message: format!("{path}: the mesh holds about {n:.2e} particles, more than 50 million. Fix: raise particle_radius or scale the mesh down"),
                    });
                }
                Ok(Some(Arc::new(s)))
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
