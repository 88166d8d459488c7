//! Surface tension (Akinci et al. 2013): a cube of fluid in weightlessness pulls itself towards a
//! ball, and does not without surface tension.

use crate::common;
use rankine::sim::World;

/// Largest distance of a particle from the centroid (m) after `t` seconds of a 12 cm cube of
/// fluid in zero gravity, with surface tension coefficient `gamma` (0: off).
fn corner_reach(gamma: f64, t: f64) -> (f64, f64) {
    let st = if gamma > 0.0 {
        format!("[surface_tension]\nmodel = \"akinci\"\ncoefficient = {gamma}\n")
    } else {
        String::new()
    };
    let scene = common::scene(&format!(
        r#"
particle_radius = 0.005
gravity = [0.0, 0.0, 0.0]
[output]
end_time = {t}
{st}
[[fluid]]
shape = "box"
min = [-0.06, -0.06, -0.06]
max = [0.06, 0.06, 0.06]
"#
    ));
    let mut w = World::new(&scene).unwrap();
    let reach = |w: &World| {
        let x = &w.state().fluid.x;
        let c = x.iter().fold(glam::DVec3::ZERO, |a, p| {
            a + glam::DVec3::new(p.x as f64, p.y as f64, p.z as f64)
        }) / x.len() as f64;
        x.iter()
            .map(|p| (glam::DVec3::new(p.x as f64, p.y as f64, p.z as f64) - c).length())
            .fold(0.0, f64::max)
    };
    let before = reach(&w);
    common::run_until(&mut w, t, |_| {});
    (before, reach(&w))
}

#[test]
fn a_weightless_cube_rounds_off_under_surface_tension() {
    // A ball of the cube's volume has radius 0.12 (3 / 4 pi)^(1/3) = 0.0744 m; the cube's corner
    // particles start 0.0952 m out. Surface tension must pull the corners in most of the way;
    // without it the corners stay put (no force acts on a cube at rest density but the
    // pressure, which is clamped at zero at a free surface).
    let (start, plain) = corner_reach(0.0, 0.5);
    let (_, tense) = corner_reach(1.0, 0.5);
    let ball = 0.12 * (3.0 / (4.0 * std::f64::consts::PI)).cbrt();
    println!(
        "surface tension: corner reach {start:.4} m at start, {plain:.4} m without, {tense:.4} m with gamma = 1 after 0.5 s (ball radius {ball:.4} m)"
    );
    assert!(
        (plain - start).abs() < 0.005,
        "the cube moved without surface tension"
    );
    // Half of the way from the corner to the ball at least.
    assert!(
        tense < start - 0.5 * (start - ball),
        "the corners did not pull in"
    );
}
