//! Scripted solids: a paddle that pushes water, a blade that spins through it and a block that
//! falls at gravity. Nothing may leak into them, and they must move the fluid as they move.

use crate::common;
use rankine::sim::World;

/// Total fluid momentum (kg m/s).
fn momentum(w: &World) -> [f64; 3] {
    let m = w.params.mass as f64;
    let mut p = [0.0; 3];
    for v in &w.state().fluid.v {
        for k in 0..3 {
            p[k] += m * v[k] as f64;
        }
    }
    p
}

const TANK: &str = r#"
particle_radius = 0.01
[output]
end_time = 1.0
[solver]
leak_guard = false
[[fluid]]
shape = "box"
min = [0.06, 0.0, 0.0]
max = [0.6, 0.2, 0.16]
[[boundary]]
shape = "container"
min = [0.0, 0.0, 0.0]
max = [0.8, 0.2, 0.4]
"#;

#[test]
fn paddle_pushes_the_fluid_forward_without_leaks() {
    // A 3 cm paddle across the tank moves at 0.3 m/s in +x for 0.6 s. The leak guard is off, so
    // the Akinci boundary alone has to keep the fluid out.
    let text = format!(
        "{TANK}{}",
        r#"
[[boundary]]
shape = "box"
min = [0.01, -0.01, -0.01]
max = [0.04, 0.21, 0.35]
[[boundary.motion]]
kind = "translate"
velocity = [0.3, 0.0, 0.0]
stop = 0.6
"#
    );
    let scene = common::scene(&text);
    let mut w = common::build(&scene).unwrap();
    let fluid_mass = w.params.mass as f64 * w.particle_count() as f64;
    let mut worst_inside = 0;
    let mut frames = 0;
    while w.time() < 0.6 - 1e-9 {
        let t = w.time() + 0.04;
        common::run_until(&mut w, t, |_| {});
        worst_inside = worst_inside.max(w.inside_solids().unwrap());
        frames += 1;
    }
    let p = momentum(&w);
    let scale = fluid_mass * 0.3;
    println!(
        "paddle: momentum {:?} kg m/s = {:.3} M v_paddle in x; worst inside_solids {worst_inside} over {frames} frames",
        p,
        p[0] / scale
    );
    assert_eq!(worst_inside, 0, "fluid leaked into the paddle or the walls");
    assert_eq!(w.state().leak_corrections, 0, "the guard is off");
    // The paddle displaces 0.3 m/s x 0.2 m x 0.16 m of water per second into a closed tank:
    // the water in front of it must move forward, so its momentum points along +x and
    // dominates the other components (which vanish by the tank's symmetry in y, and in z once
    // the wave settles).
    assert!(
        p[0] > 0.05 * scale,
        "the paddle did not push the fluid: {p:?}"
    );
    assert!(
        p[0] > 10.0 * p[1].abs(),
        "momentum is not along the paddle: {p:?}"
    );
}

#[test]
fn spinning_blade_leaves_no_fluid_inside() {
    // A blade 3 cm thick (1.5 particle diameters) turns at 6 rad/s (0.9 m/s at the tips) in a
    // tank of water for one second. With the leak guard off, the Akinci boundary of the moving
    // blade alone must keep every particle out of it at every frame.
    let scene = common::scene(
        r#"
particle_radius = 0.01
[output]
end_time = 1.0
[solver]
leak_guard = false
[[fluid]]
shape = "box"
min = [0.0, 0.0, 0.0]
max = [0.5, 0.5, 0.2]
[[boundary]]
shape = "container"
min = [0.0, 0.0, 0.0]
max = [0.5, 0.5, 0.5]
[[boundary]]
shape = "box"
min = [0.1, 0.235, 0.04]
max = [0.4, 0.265, 0.24]
[[boundary.motion]]
kind = "rotate"
angular_velocity = [0.0, 0.0, 6.0]
"#,
    );
    let mut w = common::build(&scene).unwrap();
    let mut worst = 0;
    let mut particle_steps = 0u64;
    while w.time() < 1.0 - 1e-9 {
        let t = w.time() + 0.04;
        common::run_until(&mut w, t, |w| particle_steps += w.particle_count() as u64);
        worst = worst.max(w.inside_solids().unwrap());
    }
    println!(
        "blade: worst inside_solids {worst} over {particle_steps} particle-steps, leak guard off"
    );
    assert_eq!(w.state().leak_corrections, 0, "the guard is off");
    assert_eq!(worst, 0, "fluid inside the blade at a frame");
    assert_eq!(w.state().removed, 0, "fluid escaped the tank");
    // The blade turned about its own centre: 6 rad in 1 s.
    let pose = w.bodies.pose(1);
    let turned = pose.matrix3.x_axis.y.atan2(pose.matrix3.x_axis.x);
    assert!(
        (turned - (6.0f64 - 2.0 * std::f64::consts::PI)).abs() < 1e-6,
        "turned {turned} rad"
    );
}

#[test]
fn falling_block_reaches_the_floor_at_the_analytic_time() {
    // A 10 cm block falls from rest at gravity through 0.3 m, through 8 cm of water, and must
    // stop 2 cm above the floor at t = sqrt(2 d / g) (the scripted motion of paper Fig. 10).
    let scene = common::scene(
        r#"
particle_radius = 0.01
[output]
end_time = 0.5
[[fluid]]
shape = "box"
min = [0.0, 0.0, 0.0]
max = [0.4, 0.4, 0.08]
[[boundary]]
shape = "container"
min = [0.0, 0.0, 0.0]
max = [0.4, 0.4, 0.6]
[[boundary]]
shape = "box"
min = [0.15, 0.15, 0.32]
max = [0.25, 0.25, 0.42]
[[boundary.motion]]
kind = "translate"
acceleration = [0.0, 0.0, -9.81]
distance = 0.3
"#,
    );
    let mut w = common::build(&scene).unwrap();
    let analytic = (2.0 * 0.3 / 9.81f64).sqrt();
    let mut landed = None;
    let mut dt_max: f64 = 0.0;
    let mut last = 0.0;
    common::run_until(&mut w, 0.5, |w| {
        dt_max = dt_max.max(w.time() - last);
        last = w.time();
        let bottom = w.bodies.pose(1).translation.z + 0.32;
        if landed.is_none() && bottom <= 0.02 + 1e-9 {
            landed = Some(w.time());
        }
    });
    let landed = landed.expect("the block never reached the floor");
    println!(
        "block: landed at {landed:.4} s, analytic {analytic:.4} s, largest step {dt_max:.2e} s"
    );
    // It lands within the step that contains the analytic time.
    assert!(landed >= analytic - 1e-9 && landed <= analytic + dt_max + 1e-9);
    assert_eq!(w.inside_solids().unwrap(), 0);
    assert!(w.state().fluid.v.iter().all(|v| v.is_finite()));
}
