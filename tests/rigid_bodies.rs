//! Free solids, two-way coupled with the fluid: a light block floats at the draft Archimedes
//! predicts, a heavy one sinks to the floor and rests there, and neither lets fluid inside.

use crate::common;
use rankine::sim::World;

/// A 0.2 x 0.2 x 0.16 m block of `density` released with its bottom at z0 = 0.27 m over water
/// 0.25 m deep in a 0.6 x 0.6 m tank; returns the world after `t` s, the block's bottom height
/// and its speed.
fn drop_block(density: f64, t: f64) -> (World, f64, f64) {
    let scene = common::scene(&format!(
        r#"
particle_radius = 0.01
[output]
end_time = {t}
[viscosity]
coefficient = 0.01
[[fluid]]
shape = "box"
min = [0.0, 0.0, 0.0]
max = [0.6, 0.6, 0.25]
[[boundary]]
shape = "container"
min = [0.0, 0.0, 0.0]
max = [0.6, 0.6, 0.6]
[[boundary]]
shape = "box"
min = [0.2, 0.2, 0.27]
max = [0.4, 0.4, 0.43]
density = {density}
"#
    ));
    let mut w = common::build(&scene).unwrap();
    let mut worst_inside = 0;
    while w.time() < t - 1e-9 {
        let next = w.time() + 0.1;
        common::run_until(&mut w, next, |_| {});
        worst_inside = worst_inside.max(w.inside_solids().unwrap());
    }
    let s = w.state().rigid[0];
    let bottom = s.x.z - 0.08;
    println!("block state: v {:?} w {:?}", s.v, s.w);
    assert_eq!(worst_inside, 0, "fluid inside the block");
    let speed = s.v.length();
    (w, bottom, speed)
}

#[test]
fn light_block_floats_at_the_archimedes_draft() {
    // Density 500 in water: half of the 0.16 m block is under water, draft 0.08 m. The water
    // level rises by the displaced 0.0032 m^3 over the 0.36 m^2 tank: 8.9 mm.
    let (w, bottom, speed) = drop_block(500.0, 3.0);
    let level = 0.25 + 0.2 * 0.2 * 0.08 / 0.36;
    let draft = level - bottom;
    let tilt = w.state().rigid[0].q.to_axis_angle().1.to_degrees();
    println!("floating block: bottom {bottom:.4} m, water level {level:.4} m, draft {draft:.4} m (Archimedes 0.08), speed {speed:.4} m/s, tilt {tilt:.2} deg");
    // The free surface of the fluid and the block's wetted surface are resolved to one
    // particle diameter (2r = 2 cm).
    assert!((draft - 0.08).abs() < 0.02, "draft {draft}");
    assert!(speed < 0.05, "the block is still moving at {speed} m/s");
}

#[test]
fn heavy_block_sinks_and_rests_on_the_floor() {
    let (_, bottom, speed) = drop_block(2000.0, 3.0);
    println!("sinking block: bottom {bottom:.4} m, speed {speed:.4} m/s");
    // It rests on the floor: its bottom within one particle radius of z = 0.
    assert!(bottom.abs() < 0.01, "bottom at {bottom} m");
    assert!(speed < 0.05, "the block is still moving at {speed} m/s");
}

#[test]
fn free_blocks_stack_instead_of_passing_through_each_other() {
    // Two 10 cm blocks of density 1000, one 5 cm above the other, fall through air onto the
    // floor (a puddle in a far corner is the only fluid). The upper one must come to rest on
    // the lower one: their centres 10 cm apart to within a particle radius.
    let scene = common::scene(
        r#"
particle_radius = 0.01
[output]
end_time = 1.0
[[fluid]]
shape = "box"
min = [0.0, 0.0, 0.0]
max = [0.1, 0.1, 0.04]
[[boundary]]
shape = "container"
min = [0.0, 0.0, 0.0]
max = [0.6, 0.6, 0.6]
[[boundary]]
shape = "box"
min = [0.25, 0.25, 0.1]
max = [0.35, 0.35, 0.2]
density = 1000.0
[[boundary]]
shape = "box"
min = [0.26, 0.24, 0.25]
max = [0.36, 0.34, 0.35]
density = 1000.0
"#,
    );
    let mut w = common::build(&scene).unwrap();
    common::run_until(&mut w, 1.0, |_| {});
    let (a, b) = (w.state().rigid[0], w.state().rigid[1]);
    let gap = b.x.z - a.x.z;
    println!(
        "stack: lower centre {:.4} m, upper centre {:.4} m, vertical distance {gap:.4} m, speeds {:.4} / {:.4} m/s",
        a.x.z,
        b.x.z,
        a.v.length(),
        b.v.length()
    );
    assert!(
        (a.x.z - 0.05).abs() < 0.01,
        "the lower block is not on the floor"
    );
    assert!(
        (gap - 0.1).abs() < 0.01,
        "the blocks interpenetrate or float apart: {gap} m"
    );
}
