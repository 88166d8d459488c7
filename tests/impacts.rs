//! The impact guard (`solver.max_compression`). On the reference dam break the front reaches the
//! far wall along the floor near t = 0.39 s. There the compression measured after a step (at the
//! new positions) reaches 4.3 % on a few particles in the corner, while the pressure solve
//! predicts less than 1 % for the same steps: the prediction is linear in the particle motion
//! (BENCHMARKS.md, "Impacts"). Issue 16 asks that the measured compression stay at or below 2 %
//! in every step; that bound is the test's, and the guard's definition makes it exact.

use crate::common;
use rankine::sim::{World, MAX_RETAKES};

/// What the impact guard did over a run.
struct Guarded {
    steps: u32,
    /// Steps whose first attempt exceeded the limit and was taken again.
    retaken: u32,
    /// Attempts thrown away, over all steps.
    attempts: u32,
    /// Largest compression measured after any accepted step (fraction of rho0).
    worst: f64,
}

/// The reference dam break up to `end` s with the impact guard at `limit` (largest measured
/// compression, fraction of rho0; 0: off) and particle shifting coefficient `shifting` (0: off).
fn guarded(limit: f64, shifting: f64, end: f64) -> Guarded {
    let mut scene = common::shipped("dam_break.toml");
    scene.output.end_time = end;
    scene.solver.max_compression = limit;
    scene.solver.shifting = shifting;
    let mut world = World::new(&scene).expect("world");
    let mut g = Guarded {
        steps: 0,
        retaken: 0,
        attempts: 0,
        worst: 0.0,
    };
    while world.time() < end - 1e-9 {
        let r = world.step(end - world.time()).expect("stable");
        g.steps += 1;
        assert!(
            r.retakes < MAX_RETAKES,
            "t = {:.4} s: the guard ran out of halvings ({} retakes, dt {:.2e} s, {:.2} %)",
            world.time(),
            r.retakes,
            r.dt,
            r.max_density_error * 100.0
        );
        g.retaken += u32::from(r.retakes > 0);
        g.attempts += r.retakes;
        g.worst = g.worst.max(r.max_density_error);
    }
    g
}

/// The impact guard at 2 % through the impact (0.45 s), without shifting: run once, read by
/// the two tests below.
fn guard_alone() -> &'static Guarded {
    static RUN: std::sync::OnceLock<Guarded> = std::sync::OnceLock::new();
    RUN.get_or_init(|| guarded(0.02, 0.0, 0.45))
}

#[test]
fn the_impact_guard_holds_every_step_at_its_bound() {
    let limit = 0.02;
    let g = guard_alone();
    println!(
        "impact guard at {limit}: {} steps, {} retaken, largest measured compression {:.3} %",
        g.steps,
        g.retaken,
        g.worst * 100.0
    );
    // A step is taken again only when its measured compression exceeded the limit: the impact
    // did reach above 2 % at the scene's own time step.
    assert!(
        g.retaken > 0,
        "no step exceeded the limit: the test saw no impact"
    );
    assert!(
        g.worst <= limit,
        "the measured compression reached {:.3} %",
        g.worst * 100.0
    );
}

/// The guard's cost is its thrown-away attempts (each about 1.55 steps, BENCHMARKS.md). With
/// particle shifting the impact stays near 2 % by itself (2.21 % at most over the first second
/// without the guard, BENCHMARKS.md), so the guard
/// has almost nothing left to take again: through the impact (0.45 s) the guard alone threw
/// away 38 attempts and with shifting 4 one, over the first second 70 and one (measured
/// 2026-12-24, BENCHMARKS.md). The bound asserted is a tenth of the guard alone's attempts.
#[test]
fn shifting_leaves_the_impact_guard_almost_nothing_to_retake() {
    let limit = 0.02;
    let (alone, shifted) = (guard_alone(), guarded(limit, 4.0, 0.45));
    println!(
        "impact guard at {limit} to 0.45 s: alone {} steps, {} attempts thrown away, largest {:.3} %; with shifting 4 {} steps, {} attempts, largest {:.3} %",
        alone.steps,
        alone.attempts,
        alone.worst * 100.0,
        shifted.steps,
        shifted.attempts,
        shifted.worst * 100.0
    );
    // The comparison needs an impact that the guard alone has to work on.
    assert!(
        alone.attempts >= 10,
        "the guard alone threw away only {} attempts: the test saw no impact",
        alone.attempts
    );
    assert!(
        shifted.worst <= limit,
        "the measured compression reached {:.3} % with shifting",
        shifted.worst * 100.0
    );
    assert!(
        10 * shifted.attempts <= alone.attempts,
        "with shifting the guard threw away {} attempts, alone {}",
        shifted.attempts,
        alone.attempts
    );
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
    // The guard off: the largest compression the impact reaches by itself.
    let (plain, shifted) = (guarded(0.0, 0.0, 0.45).worst, guarded(0.0, 4.0, 0.45).worst);
    println!(
        "dam break to 0.45 s, largest measured compression: plain {:.3} %, shifting 4 {:.3} %",
        plain * 100.0,
        shifted * 100.0
    );
    assert!(shifted <= plain, "shifted {shifted} > plain {plain}");
}
