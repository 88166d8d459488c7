//! Hydrostatic column (scenes/hydrostatic.toml): after settling, p = rho0 g depth in the interior,
//! rest density against the walls, compression within the solver tolerance, fluid at rest.
//! Tolerances: 5 % on pressure and 2 % on wall density are the acceptance criteria of the issue,
//! matching the usual SPH validation bounds (physics.md, "Hydrostatic"). Both pressure solvers
//! must pass the same checks.

use crate::common;
use rankine::scene::SolverKind;
use rankine::sim::World;

#[test]
fn column_settles_to_hydrostatic_pressure() {
    settles(SolverKind::Iisph);
}

#[test]
fn column_settles_to_hydrostatic_pressure_with_dfsph() {
    settles(SolverKind::Dfsph);
}

fn settles(kind: SolverKind) {
    let mut scene = common::shipped("hydrostatic.toml");
    scene.solver.kind = kind;
    let mut world = World::new(&scene).expect("world");
    let n = world.particle_count();
    let r = scene.particle_radius;
    let (g, rho0, side) = (9.81, scene.rest_density, 0.2);
    // Settle for 2.5 s, then average the pressure over 0.5 s in depth bins two diameters thick
    // (two particle layers, so that no bin aliases the layering; the solver pressure is noisy step
    // to step, and its time average is what hydrostatics predicts).
    while world.time() < 2.5 - 1e-9 {
        world.step(2.5 - world.time()).expect("stable");
    }
    let layers = 40;
    let (mut p_sum, mut d_sum, mut count) = (
        vec![0.0f64; layers],
        vec![0.0f64; layers],
        vec![0usize; layers],
    );
    let (mut wall_worst, mut wall_count) = (0.0f64, 0usize);
    let mut max_avg_err: f64 = 0.0;
    while world.time() < 3.0 - 1e-9 {
        let rep = world.step(3.0 - world.time()).expect("stable");
        max_avg_err = max_avg_err.max(rep.avg_density_error);
        assert_eq!(
            world.particle_count(),
            n,
            "no particle may leave a closed box"
        );
        let f = world.frame_fields().expect("fields");
        let top = f.x.iter().map(|x| x.z as f64).fold(f64::MIN, f64::max) + r;
        for i in 0..n {
            let (x, y, z) = (f.x[i].x as f64, f.x[i].y as f64, f.x[i].z as f64);
            let depth = top - z;
            let wall = [x, side - x, y, side - y, z]
                .into_iter()
                .fold(f64::MAX, f64::min);
            if wall < 3.0 * r {
                if depth > 6.0 * r {
                    wall_worst = wall_worst.max((f.rho[i] as f64 - rho0).abs() / rho0);
                    wall_count += 1;
                }
            } else {
                let k = ((depth / (4.0 * r)) as usize).min(layers - 1);
                p_sum[k] += f.p[i] as f64;
                d_sum[k] += depth;
                count[k] += 1;
            }
        }
    }
    let mut worst_p: f64 = 0.0;
    let mut checked = 0;
    let mut profile = Vec::new();
    for k in 0..layers {
        if count[k] == 0 {
            continue;
        }
        let (p, d) = (p_sum[k] / count[k] as f64, d_sum[k] / count[k] as f64);
        let expect = rho0 * g * d;
        profile.push(format!("{d:.3} m: {p:.0} Pa ({expect:.0})"));
        // Below the top quarter of the column, where the relative error is meaningful.
        if d > 0.1 {
            worst_p = worst_p.max((p - expect).abs() / expect);
            checked += 1;
        }
    }
    let f = world.frame_fields().expect("fields");
    let vmax = f.v.iter().map(|v| v.length() as f64).fold(0.0, f64::max);
    let vrms = (f.v.iter().map(|v| v.length_squared() as f64).sum::<f64>() / n as f64).sqrt();
    println!(
        "hydrostatic ({kind:?}): {checked} layers, worst pressure error {:.2} %; wall density worst {:.2} % over {wall_count} samples; max avg compression {:.3} %; v rms {vrms:.4} m/s, max {vmax:.4} m/s\n  profile: {}",
        100.0 * worst_p,
        100.0 * wall_worst,
        100.0 * max_avg_err,
        profile.join(", ")
    );
    assert!(checked >= 6 && wall_count > 1000);
    assert!(
        worst_p < 0.05,
        "interior pressure off by {:.2} %",
        100.0 * worst_p
    );
    assert!(
        wall_worst < 0.02,
        "wall density off by {:.2} %",
        100.0 * wall_worst
    );
    // The solver bounds the predicted average compression; the measured one may exceed it by the
    // linearisation error of one step (a few percent of the tolerance).
    assert!(
        max_avg_err <= 1.1 * scene.solver.max_avg_density_error,
        "average compression {max_avg_err}"
    );
    // At rest: rms speed below 1 % of the free-fall speed over the column, sqrt(2 g H) = 2.8 m/s.
    assert!(
        vrms < 0.01 * (2.0 * g * 0.4f64).sqrt(),
        "rms speed {vrms} m/s"
    );
}
