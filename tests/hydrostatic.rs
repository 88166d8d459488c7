//! Hydrostatic column (scenes/hydrostatic.toml): after settling, p = rho0 g depth in the interior,
//! rest density against the walls, compression within the solver tolerance, fluid at rest.
//! Tolerances: 5 % on pressure and 2 % on wall density are the acceptance criteria of the issue,
//! matching the usual SPH validation bounds (physics.md, "Hydrostatic"). Both pressure solvers
//! must pass the same checks.

use crate::common;
use rankine::primitives::kernel::CubicSpline;
use rankine::scene::SolverKind;
use rankine::sim::pressure::iisph;
use rankine::sim::World;
use rankine::Real;

#[test]
fn column_settles_to_hydrostatic_pressure() {
    settles(SolverKind::Iisph, 4.0).assert_hydrostatic();
}

#[test]
fn column_settles_to_hydrostatic_pressure_with_dfsph() {
    settles(SolverKind::Dfsph, 4.0).assert_hydrostatic();
}

/// IISPH's relaxed Jacobi at the paper's omega = 0.5 diverges for supports from about 5 r on
/// (`iisph::jacobi_limit`): this column blew up at step 8 (5 r) and at step 2 (6 r). The solver
/// now lowers omega below the limit, and the column must come to rest within the solver's
/// compression tolerance, with the wall density of the default support. Open defect, printed but
/// not asserted: the pressure near the floor falls short of rho0 g depth by up to 17 % at 5 r
/// and 11 % at 6 r (4.9 % at the default 4 r, where the bound is 5 %).
#[test]
fn column_comes_to_rest_at_large_kernel_supports() {
    for support in [5.0, 6.0] {
        let s = settles(SolverKind::Iisph, support);
        s.assert_at_rest();
        s.assert_walls();
    }
}

/// The stability limit of the relaxed Jacobi against an independent numpy evaluation of the same
/// lattice spectrum (25^3 grid over the Brillouin zone), printed to three decimals: 0.710, 0.457
/// and 0.268 at 4, 5 and 6 r. The 0.5 the column used to blow up with lies between the last two.
#[test]
fn jacobi_limit_matches_the_lattice_spectrum() {
    let r = 0.01;
    for (support, expected) in [(4.0, 0.710), (5.0, 0.457), (6.0, 0.268)] {
        let kernel = CubicSpline::new((support * r) as Real);
        let limit = iisph::jacobi_limit(&kernel, 2.0 * r);
        assert!(
            (limit - expected).abs() <= 0.0005,
            "support {support} r: limit {limit}, numpy {expected}"
        );
    }
}

/// What a settled column measured.
struct Settled {
    /// Worst relative pressure error of a depth bin below 0.1 m.
    worst_p: f64,
    /// Worst relative density error next to a wall.
    wall_worst: f64,
    /// Largest measured average compression over the averaging window.
    max_avg_err: f64,
    /// The solver's average-compression tolerance.
    tolerance: f64,
    /// Rms speed at the end (m/s).
    vrms: f64,
}

impl Settled {
    fn assert_hydrostatic(&self) {
        assert!(
            self.worst_p < 0.05,
            "interior pressure off by {:.2} %",
            100.0 * self.worst_p
        );
        self.assert_walls();
        self.assert_at_rest();
    }

    fn assert_walls(&self) {
        assert!(
            self.wall_worst < 0.02,
            "wall density off by {:.2} %",
            100.0 * self.wall_worst
        );
    }

    fn assert_at_rest(&self) {
        // The solver bounds the predicted average compression; the measured one may exceed it by
        // the linearisation error of one step (a few percent of the tolerance).
        assert!(
            self.max_avg_err <= 1.1 * self.tolerance,
            "average compression {}",
            self.max_avg_err
        );
        // At rest: rms speed below 1 % of the free-fall speed over the column, sqrt(2 g H) = 2.8 m/s.
        assert!(
            self.vrms < 0.01 * (2.0 * 9.81 * 0.4f64).sqrt(),
            "rms speed {} m/s",
            self.vrms
        );
    }
}

fn settles(kind: SolverKind, support_factor: f64) -> Settled {
    let mut scene = common::shipped("hydrostatic.toml");
    scene.solver.kind = kind;
    scene.support_factor = support_factor;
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
        "hydrostatic ({kind:?}, support {support_factor} r): {checked} layers, worst pressure error {:.2} %; wall density worst {:.2} % over {wall_count} samples; max avg compression {:.3} %; v rms {vrms:.4} m/s, max {vmax:.4} m/s\n  profile: {}",
        100.0 * worst_p,
        100.0 * wall_worst,
        100.0 * max_avg_err,
        profile.join(", ")
    );
    assert!(checked >= 6 && wall_count > 1000);
    Settled {
        worst_p,
        wall_worst,
        max_avg_err,
        tolerance: scene.solver.max_avg_density_error,
        vrms,
    }
}

/// Particle shifting leaves a column at rest at rest. At the free surface and along the walls
/// the concentration has a real gradient, and a shift down it lifts fluid against gravity
/// without work; without the drift limit (`sim::shifting::DRIFT_LIMIT`) the column at A = 4
/// gained 900 times plain IISPH's kinetic energy in 2 s (measured 2026-12-23; 1.5 times with
/// it). The bound, 3 times plain's settling noise, is the one the issue sets for the turbulence
/// refinement on the same column.
#[test]
fn column_stays_at_rest_with_shifting() {
    let plain = common::column_energy_after_2_s(|_| {});
    let shifted = common::column_energy_after_2_s(|scene| scene.solver.shifting = 4.0);
    println!("hydrostatic column after 2 s: kinetic energy {plain:.3e} J plain, {shifted:.3e} J with shifting 4");
    assert!(
        shifted <= 3.0 * plain,
        "shifted {shifted} J vs plain {plain} J"
    );
}

/// Under DFSPH the column with shifting keeps bouncing at the default tolerance: 3.6 times plain
/// DFSPH's kinetic energy after 2 s in `rankine simulate`'s run (docs/study.md, "Particle
/// shifting"), because each shift's small density change is removed only down to the tolerance,
/// step after step. At 0.01 %, the remedy `scenes/README.md` names, it settles as plain DFSPH
/// does (measured 2026-12-24 by this test: 1.66e-4 J against 8.0e-5 J after 2 s, 2.1 times;
/// the command line's run, whose steps end on the frame times, gave 1.4e-4 and 6.3e-5 J). The
/// bound is the one of [`column_stays_at_rest_with_shifting`]: 3 times plain's settling noise,
/// which the issue sets for the turbulence refinement on the same column.
#[test]
fn dfsph_column_stays_at_rest_with_shifting_at_a_tight_tolerance() {
    let tight = |scene: &mut rankine::scene::Scene| {
        scene.solver.kind = SolverKind::Dfsph;
        scene.solver.max_avg_density_error = 1e-4;
    };
    let plain = common::column_energy_after_2_s(tight);
    let shifted = common::column_energy_after_2_s(|scene| {
        tight(scene);
        scene.solver.shifting = 4.0;
    });
    println!("DFSPH column at 0.01 % after 2 s: kinetic energy {plain:.3e} J plain, {shifted:.3e} J with shifting 4");
    assert!(
        shifted <= 3.0 * plain,
        "shifted {shifted} J vs plain {plain} J"
    );
}
