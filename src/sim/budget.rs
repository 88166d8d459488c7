//! The peak memory of a run, estimated from the scene before anything is allocated, so that an
//! impossible scene (a 300 m tank, a 5000 m plane, a huge nozzle, `--resolution 16`) is refused
//! with the estimate and what to change instead of exhausting the machine.
//!
//! Counts: fluid particles from the fluid blocks' volumes and every nozzle's volume flow over its
//! active time (sinks are ignored, so this is an upper bound); boundary particles from the solids'
//! surface areas (one Akinci layer at spacing d = 2r). Bytes per particle are measured (peak RSS
//! of `rankine simulate scenes/dam_break.toml` at `--resolution` 1 and 1.5, 2026-12-16: 67.6 MB
//! for 22,500 fluid and 12,864 boundary particles, 212.8 MB for 74,925 and 28,168), with margin.

use crate::scene::{Assets, Boundary, Emitter, FluidBlock, Scene};
use crate::sim::BuildError;
use std::f64::consts::PI;

/// Bytes per fluid particle at the peak of a step (state, neighbour lists, solver scratch):
/// measured 2.7 kB, rounded up.
pub const FLUID_BYTES: f64 = 3000.0;
/// Bytes per boundary particle (position, velocity, volume, grid entry, neighbour entries).
pub const BOUNDARY_BYTES: f64 = 300.0;
/// Fixed cost of the process (binary, thread stacks, buffers), bytes.
pub const BASE_BYTES: f64 = 64.0e6;

/// What a run will hold at its peak.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Estimate {
    /// Fluid particles seeded at the start.
    pub fluid: f64,
    /// Fluid particles the nozzles add over the run (sinks not subtracted).
    pub emitted: f64,
    /// Boundary particles of every solid.
    pub boundary: f64,
    /// Peak memory (bytes).
    pub bytes: f64,
}

/// The estimate for `scene` with its loaded `assets` (mesh solids by their surface area; fluid
/// meshes by their volume).
pub fn estimate(scene: &Scene, assets: &Assets) -> Estimate {
    let d = 2.0 * scene.particle_radius;
    let fluid: f64 = scene
        .fluid
        .iter()
        .enumerate()
        .map(|(i, f)| match f {
            FluidBlock::Box(b) => (0..3).map(|k| (b.max[k] - b.min[k]).abs()).product(),
            FluidBlock::Sphere(b) => 4.0 / 3.0 * PI * b.radius.powi(3),
            FluidBlock::Mesh(m) => assets.get(&format!("fluid[{i}]")).map_or(0.0, |l| {
                l.mesh.signed_volume().abs() * m.transform.scale.powi(3)
            }),
        })
        .sum::<f64>()
        / d.powi(3);
    let emitted: f64 = scene
        .emitter
        .iter()
        .map(|e| {
            let (area, speed, start, stop) = match e {
                Emitter::Rectangle(n) => (n.width * n.height, n.speed, n.start, n.stop),
                Emitter::Circle(n) => (PI * n.radius * n.radius, n.speed, n.start, n.stop),
            };
            let end = stop.unwrap_or(f64::INFINITY).min(scene.output.end_time);
            area * speed.abs() * (end - start).max(0.0)
        })
        .sum::<f64>()
        / d.powi(3);
    let boundary: f64 = scene
        .boundary
        .iter()
        .enumerate()
        .map(|(i, b)| surface_area(b, assets, i))
        .sum::<f64>()
        / (d * d);
    let bytes = BASE_BYTES + (fluid + emitted) * FLUID_BYTES + boundary * BOUNDARY_BYTES;
    Estimate {
        fluid,
        emitted,
        boundary,
        bytes,
    }
}

/// Surface area (m^2) of boundary entry `i`.
fn surface_area(b: &Boundary, assets: &Assets, i: usize) -> f64 {
    let boxed = |min: [f64; 3], max: [f64; 3]| {
        let e = [0, 1, 2].map(|k| (max[k] - min[k]).abs());
        2.0 * (e[0] * e[1] + e[1] * e[2] + e[2] * e[0])
    };
    match b {
        Boundary::Container(c) => boxed(c.min, c.max),
        Boundary::Box(c) => boxed(c.min, c.max),
        Boundary::Sphere(s) => 4.0 * PI * s.radius * s.radius,
        Boundary::Cylinder(c) => 2.0 * PI * c.radius * (c.height.abs() + c.radius),
        Boundary::Plane(p) => p.size * p.size,
        Boundary::Hemisphere(h) => 3.0 * PI * h.radius * h.radius,
        Boundary::Mesh(m) => mesh_area(assets, i, m.transform.scale),
        Boundary::Vdb(v) => mesh_area(assets, i, v.transform.scale),
    }
}

fn mesh_area(assets: &Assets, i: usize, scale: f64) -> f64 {
    assets
        .get(&format!("boundary[{i}]"))
        .map_or(0.0, |l| l.mesh.area() * scale * scale)
}

/// Refuses when the estimate exceeds the memory available: the message gives the estimate, its
/// parts and what to change.
pub fn check(scene: &Scene, assets: &Assets) -> Result<Estimate, BuildError> {
    refuse_oversized(scene, assets).map_err(|message| BuildError::Memory {
        scene: scene.name.clone(),
        message,
    })
}

fn refuse_oversized(scene: &Scene, assets: &Assets) -> Result<Estimate, String> {
    let e = estimate(scene, assets);
    let Some(available) = crate::memory::available() else {
        return Ok(e);
    };
    if e.bytes <= available {
        return Ok(e);
    }
    let gb = |b: f64| b / 1.0e9;
    Err(format!(
        "the run needs about {:.1} GB at its peak ({:.3e} fluid particles{}, {:.3e} boundary particles at particle_radius {} m), but {:.1} GB are available. Fix: raise particle_radius (memory falls with its cube), shrink the largest solid or fluid block, shorten the nozzles' active time, or run on a machine with more memory (RANKINE_MAX_MEMORY_MB=N sets the limit in MB instead of reading it from the machine)",
        gb(e.bytes),
        e.fluid,
        if e.emitted > 0.0 {
            format!(" and {:.3e} more from the nozzles", e.emitted)
        } else {
            String::new()
        },
        e.boundary,
        scene.particle_radius,
        gb(available)
    ))
}
