//! A scene built in code, simulated for a quarter of a second, and its last state meshed with
//! anisotropic kernels: rankine used as a library, without the command line or a cache.
//!
//!   cargo run --release --example simulate_and_mesh [OUT.ply]

// Positions are Real (f32, or f64 with the `f64` feature); the cast is a no-op in one of them.
#![allow(clippy::unnecessary_cast)]

use rankine::scene::{Boundary, Container, FluidBlock, FluidBox, TurbulenceModel};
use rankine::{reconstruct, Scene, SurfaceParams, World};
use std::path::{Path, PathBuf};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    // A 0.2 m column of water collapsing in a 0.5 x 0.2 x 0.3 m tank, r = 1 cm, with the
    // Rankine refinement at beta = 0.6.
    let mut scene = Scene::new(0.01, 0.25);
    scene.name = "example_dam_break".into();
    scene.fluid.push(FluidBlock::Box(FluidBox {
        min: [0.0, 0.0, 0.0],
        max: [0.2, 0.2, 0.2],
        velocity: [0.0; 3],
    }));
    scene.boundary.push(Boundary::Container(Container {
        min: [0.0, 0.0, 0.0],
        max: [0.5, 0.2, 0.3],
        motion: Vec::new(),
    }));
    scene.turbulence.model = TurbulenceModel::Rankine;
    scene.turbulence.beta = 0.6;
    rankine::scene::revalidate(&scene, Path::new("example scene"))?;

    let mut world = World::new(&scene)?;
    let end = scene.output.end_time;
    while world.time() < end - 1e-9 {
        world.step(end - world.time())?;
    }
    println!(
        "simulated {} particles to t = {:.3} s, kinetic energy {:.4} J",
        world.particle_count(),
        world.time(),
        world.kinetic_energy()
    );

    let positions: Vec<[f32; 3]> = world
        .frame_fields()?
        .x
        .iter()
        .map(|p| p.to_array().map(|c| c as f32))
        .collect();
    let params = SurfaceParams {
        particle_radius: scene.particle_radius,
        ..SurfaceParams::default()
    };
    let (mesh, stats) = reconstruct(&positions, &params);
    println!(
        "surface: {} vertices, {} triangles ({} particles)",
        mesh.vertices.len(),
        mesh.triangles.len(),
        stats.particles
    );
    if mesh.triangles.is_empty() {
        return Err("the surface has no triangles".into());
    }

    let out = std::env::args()
        .nth(1)
        .map(PathBuf::from)
        .unwrap_or_else(|| std::env::temp_dir().join("rankine_example_surface.ply"));
    let mut file = std::io::BufWriter::new(std::fs::File::create(&out)?);
    rankine::io::ply::write_mesh(&mut file, &[], &mesh)?;
    println!("wrote {}", out.display());
    Ok(())
}
