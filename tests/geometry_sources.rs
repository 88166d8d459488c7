//! Solids from OBJ meshes and OpenVDB level sets: surface sampling density and coverage, the
//! volume of fluid filling a closed mesh, and a VDB sphere that behaves like the analytic one.

use crate::common;
use rankine::sim::World;

/// Boundary particles of solid `k` (m).
fn body_points(w: &World, k: u32) -> Vec<[f64; 3]> {
    w.boundary
        .x
        .iter()
        .zip(&w.boundary.body)
        .filter(|(_, &b)| b == k)
        .map(|(x, _)| [x.x as f64, x.y as f64, x.z as f64])
        .collect()
}

fn dist(a: [f64; 3], b: [f64; 3]) -> f64 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
}

const FREE: &str = r#"
particle_radius = 0.005
gravity = [0.0, 0.0, 0.0]
[output]
end_time = 0.0
[[boundary]]
shape = "container"
min = [-0.5, -0.5, -0.5]
max = [0.5, 0.5, 0.5]
"#;

#[test]
fn obj_surface_is_sampled_at_the_particle_spacing() {
    // The test cube (0.2 m, 32 triangles of very different sizes from the 4x4 face grids)
    // placed in free space, r = 5 mm, so spacing s = 1 cm.
    let scene = common::scene_with_assets(&format!(
        "{FREE}{}",
        r#"
[[fluid]]
shape = "box"
min = [-0.45, -0.45, -0.45]
max = [-0.4, -0.4, -0.4]
[[boundary]]
shape = "mesh"
path = "assets/cube_test.obj"
"#
    ));
    let w = common::build(&scene).unwrap();
    let pts = body_points(&w, 1);
    let s = 0.01;
    let nn: Vec<f64> = pts
        .iter()
        .enumerate()
        .map(|(i, &p)| {
            pts.iter()
                .enumerate()
                .filter(|(j, _)| *j != i)
                .map(|(_, &q)| dist(p, q))
                .fold(f64::INFINITY, f64::min)
        })
        .collect();
    let mean = nn.iter().sum::<f64>() / nn.len() as f64;
    let min = nn.iter().copied().fold(f64::INFINITY, f64::min);
    // Coverage: every point of a fine grid on the cube's faces (moved in by the boundary
    // offset, like the particles) has a boundary particle within one spacing.
    let mut worst_gap: f64 = 0.0;
    let offset = {
        // The particles sit behind the surface by the same offset everywhere: read it back.
        pts.iter()
            .map(|p| 0.1 - p[0].abs().max(p[1].abs()).max((p[2] - 0.1).abs()))
            .sum::<f64>()
            / pts.len() as f64
    };
    // The particles sample the cube shrunk by the offset.
    let area = 6.0 * (0.2 - 2.0 * offset).powi(2);
    let target = area / (s * s);
    let n = 40;
    for face in 0..6 {
        for i in 0..=n {
            for j in 0..=n {
                let (a, b) = (
                    -0.1 + 0.2 * i as f64 / n as f64,
                    -0.1 + 0.2 * j as f64 / n as f64,
                );
                let h = 0.1 - offset;
                let (a, b) = (a * h / 0.1, b * h / 0.1);
                let p = match face {
                    0 => [h, a, 0.1 + b],
                    1 => [-h, a, 0.1 + b],
                    2 => [a, h, 0.1 + b],
                    3 => [a, -h, 0.1 + b],
                    4 => [a, b, 0.1 + h],
                    _ => [a, b, 0.1 - h],
                };
                let gap = pts
                    .iter()
                    .map(|&q| dist(p, q))
                    .fold(f64::INFINITY, f64::min);
                worst_gap = worst_gap.max(gap);
            }
        }
    }
    println!(
        "OBJ cube: {} particles for {target:.0} = area / s^2; nearest-neighbour mean {:.3} s, min {:.3} s; largest gap {:.3} s; offset {:.2} mm",
        pts.len(),
        mean / s,
        min / s,
        worst_gap / s,
        offset * 1e3
    );
    // Count: the sampler targets the offset area / s^2 to 1 % (solid_mesh::sample_surface),
    // estimated from the sharp edges to first order in the offset; the Poisson
    // disk keeps points at least 0.3 s apart by construction of its search range.
    assert!((pts.len() as f64 / target - 1.0).abs() < 0.02);
    assert!(min >= 0.3 * s, "two boundary particles closer than 0.3 s");
    // A square lattice at density 1/s^2 has nearest neighbours at exactly s; a Poisson-disk set
    // of the same density has them between 0.8 s and s (random close packing of disks).
    assert!((0.7 * s..=1.1 * s).contains(&mean), "mean spacing {mean}");
    // No hole the fluid (lattice spacing s) could slip through: the kernel support is 2 s.
    assert!(worst_gap <= s, "a gap of {worst_gap} m in the boundary");
}

#[test]
fn closed_meshes_fill_with_their_volume() {
    // Fluid seeded inside a closed mesh: each particle owns (2r)^3, so the count times (2r)^3
    // must match the mesh volume within 3 % (issue 4).
    for (file, volume) in [
        ("assets/cube_test.obj", 0.008),
        ("assets/torus_test.obj", 7.349484e-3),
    ] {
        let scene = common::scene_with_assets(&format!(
            "{FREE}[[fluid]]\nshape = \"mesh\"\npath = \"{file}\"\n"
        ));
        let w = common::build(&scene).unwrap();
        let filled = w.particle_count() as f64 * 0.01f64.powi(3);
        let err = filled / volume - 1.0;
        println!(
            "fill {file}: {} particles, {filled:.6} m^3 against {volume:.6} ({:+.2} %)",
            w.particle_count(),
            100.0 * err
        );
        assert!(err.abs() < 0.03, "{file}: {:.2} %", 100.0 * err);
    }
}

fn sphere_scene(obstacle: &str) -> String {
    format!(
        r#"
particle_radius = 0.005
[output]
end_time = 0.6
[[fluid]]
shape = "box"
min = [0.0, 0.0, 0.0]
max = [0.4, 0.4, 0.16]
[[boundary]]
shape = "container"
min = [0.0, 0.0, 0.0]
max = [0.4, 0.4, 0.4]
{obstacle}
"#
    )
}

#[test]
fn vdb_sphere_matches_the_analytic_sphere() {
    // The shipped level set (scenes/assets/make_vdb.py): a sphere of radius 0.1 m, voxel 5 mm,
    // placed half-submerged; against an analytic sphere of the same radius and place.
    let analytic = common::scene_with_assets(&sphere_scene(
        "[[boundary]]\nshape = \"sphere\"\ncenter = [0.2, 0.2, 0.12]\nradius = 0.1\n",
    ));
    let vdb = common::scene_with_assets(&sphere_scene(
        "[[boundary]]\nshape = \"vdb\"\npath = \"assets/sphere_level_set.vdb\"\ntransform = { translation = [0.2, 0.2, 0.12] }\n",
    ));
    let mut a = common::build(&analytic).unwrap();
    let mut v = common::build(&vdb).unwrap();
    let (na, nv) = (body_points(&a, 1).len(), body_points(&v, 1).len());
    let (fa, fv) = (a.particle_count(), v.particle_count());
    common::run_until(&mut a, 0.6, |_| {});
    common::run_until(&mut v, 0.6, |_| {});
    let speed = |w: &World| rankine::sim::diagnostics::max_speed(&w.state().fluid.v);
    println!(
        "VDB sphere: {nv} boundary particles against {na} analytic ({:+.2} %); fluid {fv} against {fa}; after 0.6 s max speed {:.4} against {:.4} m/s, inside {} / {}, leak-guard corrections {} / {}",
        100.0 * (nv as f64 / na as f64 - 1.0),
        speed(&v),
        speed(&a),
        v.inside_solids().unwrap(),
        a.inside_solids().unwrap(),
        v.state().leak_corrections,
        a.state().leak_corrections
    );
    assert!(
        (nv as f64 / na as f64 - 1.0).abs() < 0.05,
        "boundary counts differ by more than 5 %"
    );
    // Seeding excludes the same ball: the lattice sites differ only where the level set's
    // voxel-scale error moves the surface across a site.
    assert!((fv as f64 / fa as f64 - 1.0).abs() < 0.01);
    // The fluid settles against both alike: a hole in the boundary would let a jet fall into
    // the sphere, far faster than the settling flow of the analytic run.
    assert!(
        speed(&v) < 1.5 * speed(&a),
        "the fluid around the VDB sphere does not settle like the analytic one"
    );
    assert_eq!(a.inside_solids().unwrap(), 0);
    assert_eq!(v.inside_solids().unwrap(), 0);
    assert_eq!(v.state().removed, 0);
}

/// A box of fluid declared flush inside a container holds exactly its volume, (L / 2r)^3 sites,
/// at every resolution: the sites against a wall lie exactly r from it, and single precision
/// must not drop them. (At r = 2.5 mm, 0.2 m from the origin, a whole layer was lost per wall
/// before the seeding tolerance was widened; at r = 1 cm the propeller scene lost 1,185 sites.)
#[test]
fn a_flush_box_holds_its_whole_lattice_at_any_resolution() {
    for (r, side) in [
        (0.01f64, 0.6f64),
        (0.005, 0.2),
        (0.0025, 0.2),
        (0.005 / 1.5, 0.2),
    ] {
        let scene = common::scene(&format!(
            "particle_radius = {r}\n[output]\nend_time = 0.1\n\
             [[fluid]]\nshape = \"box\"\nmin = [0.0, 0.0, 0.0]\nmax = [{side}, {side}, {side}]\n\
             [[boundary]]\nshape = \"container\"\nmin = [0.0, 0.0, 0.0]\nmax = [{side}, {side}, {side}]\n"
        ));
        let n = (side / (2.0 * r) + 1e-6).floor() as usize;
        let w = common::build(&scene).unwrap();
        assert_eq!(w.particle_count(), n * n * n, "r = {r} m, side {side} m");
    }
}
