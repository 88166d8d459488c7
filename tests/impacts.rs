//! The impact guard (`solver.max_compression`). On the reference dam break the front reaches the
//! far wall along the floor near t = 0.39 s. There the compression measured after a step (at the
//! new positions) reaches 4.3 % on a few particles in the corner, while the pressure solve
//! predicts less than 1 % for the same steps: the prediction is linear in the particle motion
//! (BENCHMARKS.md, "Impacts"). Issue 16 asks that the measured compression stay at or below 2 %
//! in every step; that bound is the test's, and the guard's definition makes it exact.

use crate::common;
use rankine::sim::{World, MAX_RETAKES};

#[test]
fn the_impact_guard_holds_every_step_at_its_bound() {
    let end = 0.45;
    let limit = 0.02;
    let mut scene = common::shipped("dam_break.toml");
    scene.output.end_time = end;
    scene.solver.max_compression = limit;
    let mut world = World::new(&scene).expect("world");
    let (mut retaken, mut worst, mut steps) = (0u32, 0.0f64, 0u32);
    while world.time() < end - 1e-9 {
        let r = world.step(end - world.time()).expect("stable");
        steps += 1;
        assert!(
            r.retakes < MAX_RETAKES,
            "t = {:.4} s: the guard ran out of halvings ({} retakes, dt {:.2e} s, {:.2} %)",
            world.time(),
            r.retakes,
            r.dt,
            r.max_density_error * 100.0
        );
        retaken += u32::from(r.retakes > 0);
        worst = worst.max(r.max_density_error);
    }
    println!(
        "impact guard at {limit}: {steps} steps, {retaken} retaken, largest measured compression {:.3} %",
        worst * 100.0
    );
    // A step is taken again only when its measured compression exceeded the limit: the impact
    // did reach above 2 % at the scene's own time step.
    assert!(
        retaken > 0,
        "no step exceeded the limit: the test saw no impact"
    );
    assert!(
        worst <= limit,
        "the measured compression reached {:.3} %",
        worst * 100.0
    );
}

/// Largest compression measured after any step of the reference dam break up to `end` s, with
/// particle shifting coefficient `shifting` (0: off).
fn largest_compression(shifting: f64, end: f64) -> f64 {
    let mut scene = common::shipped("dam_break.toml");
    scene.output.end_time = end;
    scene.solver.shifting = shifting;
    let mut world = World::new(&scene).expect("world");
    let mut worst = 0.0f64;
    while world.time() < end - 1e-9 {
        let r = world.step(end - world.time()).expect("stable");
        worst = worst.max(r.max_density_error);
    }
    worst
}

/// Particle shifting (`solver.shifting`) moves particles after the pressure solve, so it could
/// compress them where the solve did not look. Its diffusion coefficient is capped at a quarter
/// of the lattice's monotone limit (`sim::shifting`); uncapped, the dam break's impact took it
/// to 5.6 times that limit and its largest measured compression to 5.4 %. With the cap, through
/// the impact (0.45 s, the shipped scene with its Rankine refinement, measured 2026-12-23) the
/// largest measured compression is lower than without shifting, not higher: 2.21 % against
/// 4.26 %.
#[test]
fn shifting_does_not_harden_the_dam_break_impact() {
    let (plain, shifted) = (
        largest_compression(0.0, 0.45),
        largest_compression(4.0, 0.45),
    );
    println!(
        "dam break to 0.45 s, largest measured compression: plain {:.3} %, shifting 4 {:.3} %",
        plain * 100.0,
        shifted * 100.0
    );
    assert!(shifted <= plain, "shifted {shifted} > plain {plain}");
}
