//! Taylor-Green vortices decaying in a free-slip box: the Rankine refinement must give back part
//! of what SPH dissipates (kinetic energy rises with beta) and never more than viscosity allows
//! (never above the analytic viscous decay exp(-4 nu k^2 t)).
//!
//! Setup (the issue's): r = 5 mm (d = 1 cm), cells of side L = `cell` d holding one vortex each,
//! u = U sin(kx) cos(ky), v = -U cos(kx) sin(ky), k = pi / L, U = 0.1 m/s, in a closed box
//! 6 d deep (every mid-plane particle has its full kernel support), zero gravity, free-slip
//! walls, artificial viscosity nu = 0.002 m^2/s, fixed dt = 2.5 ms. The velocity field is set
//! through the library (`World::restore`).

use crate::common;
use rankine::sim::World;
use rankine::{Real, Vec3};

const NU: f64 = 0.002;
const U: f64 = 0.1;
const D: f64 = 0.01;

/// Kinetic energy E(t)/E(0) at `times` (s) and the analytic viscous decay there, for `n` x `n`
/// cells of side `cell` d under turbulence `model` with core control `beta`.
fn taylor_green(cell: f64, n: usize, model: &str, beta: f64, times: &[f64]) -> Vec<(f64, f64)> {
    taylor_green_with(cell, n, model, beta, "", 0.0, times)
}

/// [`taylor_green`] with particle shifting coefficient `shifting` (`solver.shifting`; 0: off).
fn taylor_green_shifted(
    cell: f64,
    n: usize,
    model: &str,
    beta: f64,
    shifting: f64,
    times: &[f64],
) -> Vec<(f64, f64)> {
    taylor_green_with(cell, n, model, beta, "", shifting, times)
}

/// The `[turbulence]` line of the potential induction, for [`taylor_green_with`] (its default
/// `interval`, a give-back every 3rd step).
const POTENTIAL: &str = "induction = \"potential\"";

/// The potential induction giving back on every step (`interval = 1`).
const POTENTIAL_EVERY_STEP: &str = "induction = \"potential\"\ninterval = 1";

/// [`taylor_green`] with more of the refinement's settings, `refinement` (`[turbulence]` lines
/// such as [`POTENTIAL`] or `interval = 1`, used when `model` is `"rankine"`; "" for the
/// defaults), and particle shifting coefficient `shifting`.
fn taylor_green_with(
    cell: f64,
    n: usize,
    model: &str,
    beta: f64,
    refinement: &str,
    shifting: f64,
    times: &[f64],
) -> Vec<(f64, f64)> {
    let refinement = if model == "rankine" && !refinement.is_empty() {
        format!("{refinement}\n")
    } else {
        String::new()
    };
    let (lc, depth) = (cell * D, 6.0 * D);
    let l = n as f64 * lc;
    let scene = common::scene(&format!(
        "particle_radius = {r}\ngravity = [0.0, 0.0, 0.0]\n[output]\nend_time = {end}\n\
         [viscosity]\nmodel = \"artificial\"\ncoefficient = {NU}\n[solver]\ndt = 0.0025\nshifting = {shifting}\n\
         [turbulence]\nmodel = \"{model}\"\nbeta = {beta}\n{refinement}\
         [[fluid]]\nshape = \"box\"\nmin = [0.0, 0.0, 0.0]\nmax = [{l}, {l}, {depth}]\n\
         [[boundary]]\nshape = \"container\"\nmin = [0.0, 0.0, 0.0]\nmax = [{l}, {l}, {depth}]\n",
        r = 0.5 * D,
        end = times.last().unwrap(),
    ));
    let mut w = World::new(&scene).unwrap();
    let mut state = w.state().clone();
    let k = std::f64::consts::PI / lc;
    for (x, v) in state.fluid.x.iter().zip(state.fluid.v.iter_mut()) {
        let (sx, cx) = (k * x.x as f64).sin_cos();
        let (sy, cy) = (k * x.y as f64).sin_cos();
        *v = Vec3::new((U * sx * cy) as Real, (-U * cx * sy) as Real, 0.0);
    }
    w.restore(state).unwrap();
    let e0 = w.kinetic_energy();
    times
        .iter()
        .map(|&t| {
            common::run_until(&mut w, t, |_| {});
            (w.kinetic_energy() / e0, (-4.0 * NU * k * k * t).exp())
        })
        .collect()
}

/// E/E0 at every sample time for each beta (beta 0 = plain IISPH, `model = "none"`).
fn sweep(cell: f64, n: usize, betas: &[f64], times: &[f64]) -> Vec<Vec<(f64, f64)>> {
    sweep_with("", cell, n, betas, times)
}

/// [`sweep`] with more of the refinement's settings (`refinement`, as for
/// [`taylor_green_with`]).
fn sweep_with(
    refinement: &str,
    cell: f64,
    n: usize,
    betas: &[f64],
    times: &[f64],
) -> Vec<Vec<(f64, f64)>> {
    betas
        .iter()
        .map(|&b| {
            let model = if b == 0.0 { "none" } else { "rankine" };
            taylor_green_with(cell, n, model, b, refinement, 0.0, times)
        })
        .collect()
}

fn print(name: &str, betas: &[f64], times: &[f64], runs: &[Vec<(f64, f64)>]) {
    for (b, run) in betas.iter().zip(runs) {
        let row: Vec<String> = times
            .iter()
            .zip(run)
            .map(|(t, (e, a))| format!("t {t}: {e:.4} (analytic {a:.4})"))
            .collect();
        println!("{name}, beta {b}: E/E0 {}", row.join(", "));
    }
}

const BETAS: [f64; 4] = [0.0, 0.2, 0.6, 1.0];

#[test]
fn energy_rises_with_beta_and_stays_below_the_viscous_decay() {
    let times = [0.25, 0.5, 0.75, 1.0];
    let runs = sweep(20.0, 1, &BETAS, &times);
    print("Taylor-Green 20 d cell", &BETAS, &times, &runs);
    assert_rises_with_beta_below_the_decay(&times, &runs);
}

/// The same with the potential induction (`turbulence.induction = "potential"`; measured
/// 2026-12-24, eighth session, its sums in pass 2: E/E0 at 1 s 0.0655 / 0.0780 / 0.1079 at
/// beta 0.2 / 0.6 / 1, plain 0.0641, analytic 0.1389).
#[test]
fn potential_energy_rises_with_beta_and_stays_below_the_viscous_decay() {
    let times = [0.25, 0.5, 0.75, 1.0];
    let runs = sweep_with(POTENTIAL, 20.0, 1, &BETAS, &times);
    print("Taylor-Green 20 d cell, potential", &BETAS, &times, &runs);
    assert_rises_with_beta_below_the_decay(&times, &runs);
}

/// The same with the refinement giving back on every step (`turbulence.interval = 1`,
/// Algorithm 1 as written; the default gives back every third step, with the loss measured
/// and summed every step), and the 20 d closure target with it (measured 2026-12-24:
/// E/E0 at 1 s 0.0860 at beta 1, plain 0.0641, analytic 0.1389: 29.3 % of the gap; every
/// third step 29.8 %).
#[test]
fn refinement_every_step_rises_with_beta_and_closes_a_quarter_of_the_20d_gap() {
    let times = [0.25, 0.5, 0.75, 1.0];
    let runs = sweep_with("interval = 1", 20.0, 1, &BETAS, &times);
    print("Taylor-Green 20 d cell, every step", &BETAS, &times, &runs);
    assert_rises_with_beta_below_the_decay(&times, &runs);
    let gap = closed_gap(&runs);
    println!(
        "Taylor-Green 20 d cell, every step: beta 1 closes {:.1} % of the gap",
        100.0 * gap
    );
    assert!(gap >= 0.25);
}

/// The full Taylor-Green acceptance, met by the potential induction at beta 1: at least
/// a quarter of the gap to the analytic decay closed at 1 s on the 20 d cell, at least half at
/// 0.1 s on 6 d cells, and never above the analytic decay at any sample (every 0.01 s on the 6 d
/// cells, where the Rankine sum overshoots by 35 %). Measured 2026-12-25 (eleventh session) with
/// the default give-back every 3rd step: 58.6 % and 53.9 %, largest E / analytic on the 6 d
/// cells 0.962 (docs/study.md, "The potential induction every k-th step").
#[test]
fn potential_closes_both_gaps_without_overshoot() {
    potential_acceptance(POTENTIAL);
}

/// [`potential_closes_both_gaps_without_overshoot`] with the give-back on every step
/// (`interval = 1`). Measured 2026-12-24 (eighth session, the induction's sums in pass 2 of the
/// neighbour build): 58.5 % and 51.9 %, largest E / analytic 0.856 and 0.962 (docs/study.md, "A
/// non-local induction" and "The potential's sums in pass 2").
#[test]
fn potential_every_step_closes_both_gaps_without_overshoot() {
    potential_acceptance(POTENTIAL_EVERY_STEP);
}

/// The Taylor-Green acceptance of the potential induction with the `[turbulence]` lines
/// `refinement`.
fn potential_acceptance(refinement: &str) {
    let coarse = [0.25, 0.5, 0.75, 1.0];
    let fine: Vec<f64> = (1..=10).map(|k| 0.01 * k as f64).collect();
    for (cell, n, times, target) in [(20.0, 1, &coarse[..], 0.25), (6.0, 4, &fine[..], 0.5)] {
        let runs = sweep_with(refinement, cell, n, &[0.0, 1.0], times);
        print(
            &format!("Taylor-Green {cell} d cells, {refinement}"),
            &[0.0, 1.0],
            times,
            &runs,
        );
        let gap = closed_gap(&runs);
        println!(
            "Taylor-Green {cell} d cells: the potential at beta 1 closes {:.1} % of the gap",
            100.0 * gap
        );
        assert!(
            gap >= target,
            "{cell} d: closes {:.1} % of the gap",
            100.0 * gap
        );
        for run in &runs {
            for (&t, &(e, a)) in times.iter().zip(run) {
                assert!(
                    e <= a,
                    "{cell} d: E/E0 {e} above the viscous decay {a} at {t} s"
                );
            }
        }
    }
}

/// Energy rises strictly with beta at every sample time, and no run passes the analytic decay.
fn assert_rises_with_beta_below_the_decay(times: &[f64], runs: &[Vec<(f64, f64)>]) {
    for s in 0..times.len() {
        for b in 1..BETAS.len() {
            assert!(
                runs[b][s].0 > runs[b - 1][s].0,
                "at t = {} s beta {} keeps {} <= beta {}'s {}",
                times[s],
                BETAS[b],
                runs[b][s].0,
                BETAS[b - 1],
                runs[b - 1][s].0
            );
        }
        for (b, run) in BETAS.iter().zip(runs) {
            assert!(
                run[s].0 <= run[s].1,
                "beta {b} keeps {} at t = {} s, above the viscous decay {}",
                run[s].0,
                times[s],
                run[s].1
            );
        }
    }
}

/// The gap between the first run (plain IISPH) and the analytic decay closed by the last run
/// at the last sample.
fn closed_gap(runs: &[Vec<(f64, f64)>]) -> f64 {
    let (plain, full) = (
        runs[0].last().unwrap(),
        runs.last().unwrap().last().unwrap(),
    );
    (full.0 - plain.0) / (plain.1 - plain.0)
}

/// The first closure target: at beta 1 the refinement closes at least a quarter of the gap
/// between plain IISPH and the analytic decay at 1 s on a 20 d cell. Measured 2026-12-20: plain
/// 0.0641, beta 1 0.0860, analytic 0.1389, 29.3 % (before the sealed-box target of
/// `pressure::target_density`: plain 0.0219, beta 1 0.0423, 17.4 %).
#[test]
fn beta_one_closes_a_quarter_of_the_gap_for_20d_cells() {
    let times = [0.5, 1.0];
    let runs = sweep(20.0, 1, &[0.0, 1.0], &times);
    let gap = closed_gap(&runs);
    println!(
        "Taylor-Green 20 d cell: beta 1 closes {:.1} % of the gap",
        100.0 * gap
    );
    assert!(gap >= 0.25);
}

/// Open defect (`cargo test --release -- --ignored`): on 6 d cells (4 x 4 of them) beta 1
/// overshoots the analytic decay (2026-12-20: 0.4195 against 0.3340 at 0.05 s, 0.1459 against
/// 0.1116 at 0.1 s; plain 0.2602 and 0.0480). At a 12 d wavelength the lattice gain is about
/// 0.5, so the refinement gives back half of all the loss, the physical viscous loss included,
/// which it cannot tell from the numerical one; plain IISPH loses only 1.23 times the viscous
/// rate there, so any give-back above a fifth overshoots (docs/study.md). With the solve
/// converged (tolerance 0.001 %, 2026-12-23) it does not overshoot (beta 1 0.3129 and 0.0464,
/// plain 0.1999 and 0.0123) but closes only 34 % of the gap at 0.1 s. Particle shifting meets
/// this target without the refinement (77 %, `shifting_keeps_the_vortex_below_the_viscous_decay`);
/// shifting and beta 1 together overshoot it, by up to twice the analytic decay at 0.1 s
/// (docs/study.md). The default give-back every third step overshoots as every step does (1.351
/// times the analytic decay, 2026-12-24). The potential induction (`induction = "potential"`)
/// meets it: `potential_closes_both_gaps_without_overshoot`.
#[test]
#[ignore = "open defect: beta 1 overshoots the viscous decay on 6 d cells (docs/study.md)"]
fn beta_one_closes_half_the_gap_for_6d_cells_without_overshoot() {
    let times = [0.05, 0.1];
    let runs = sweep(6.0, 4, &[0.0, 1.0], &times);
    print("Taylor-Green 6 d cells", &[0.0, 1.0], &times, &runs);
    let gap = closed_gap(&runs);
    assert!(gap >= 0.5, "beta 1 closes {:.1} % of the gap", 100.0 * gap);
    for run in &runs {
        for &(e, a) in run {
            assert!(e <= a, "E/E0 {e} above the viscous decay {a}");
        }
    }
}

/// `scenes/taylor_green.toml` (its `[initial_velocity]` table) is this file's 20 d setup: the
/// same particles with the same starting energy, decaying the same way. 1e-6: the two paths set
/// the same f32 velocities, so only the order of float operations in the restore may differ.
#[test]
fn the_shipped_scene_is_the_tested_setup() {
    let scene = common::shipped("taylor_green.toml");
    let mut w = World::new(&scene).unwrap();
    let k = std::f64::consts::PI / (20.0 * D);
    let e_expected: f64 = w
        .state()
        .fluid
        .x
        .iter()
        .map(|x| {
            let (sx, cx) = (k * x.x as f64).sin_cos();
            let (sy, cy) = (k * x.y as f64).sin_cos();
            let (u, v) = ((U * sx * cy) as f32 as f64, (-U * cx * sy) as f32 as f64);
            0.5 * w.params.mass as f64 * (u * u + v * v)
        })
        .sum();
    let e0 = w.kinetic_energy();
    assert!(
        (e0 / e_expected - 1.0).abs() < 1e-6,
        "start energy {e0} J vs {e_expected} J"
    );
    common::run_until(&mut w, 0.25, |_| {});
    let from_scene = w.kinetic_energy() / e0;
    let from_library = taylor_green(20.0, 1, "none", 0.0, &[0.25])[0].0;
    println!("Taylor-Green at 0.25 s: E/E0 {from_scene:.6} from the scene, {from_library:.6} through the library");
    assert!((from_scene / from_library - 1.0).abs() < 1e-6);
}

/// The fluid fills the closed box, so the pressure solve targets its mean density instead of
/// rho0 (`pressure::target_density`); the free-surface scenes keep rho0.
#[test]
fn only_a_fluid_that_fills_its_container_is_sealed() {
    assert!(World::new(&common::shipped("taylor_green.toml"))
        .unwrap()
        .sealed());
    for name in ["dam_break.toml", "hydrostatic.toml"] {
        assert!(
            !World::new(&common::shipped(name)).unwrap().sealed(),
            "{name}"
        );
    }
    // The smallest support the scene accepts: a flat free surface then lacks only 1.5 % of
    // rho0, and the open column must still not count as sealed.
    let mut column = common::shipped("hydrostatic.toml");
    column.support_factor = 2.5;
    assert!(!World::new(&column).unwrap().sealed());
}

/// In the sealed box the SPH density of the moving particles drifts above rho0 on average (the
/// kernel sum of a disordered arrangement exceeds the lattice's), and no pressure can remove a
/// mean compression from a fluid whose volume is fixed. A solver that tries presses the whole box
/// at its tolerance: mean pressures of 130-220 Pa at 0.2-0.3 s (docs/study.md), against the
/// vortex's own pressure range rho U^2 = 10 Pa (p = rho U^2/4 (cos 2kx + cos 2ky)), which a
/// clamped (p >= 0) field carries over a background of rho U^2 / 2 = 5 Pa. Bound: ten times that
/// background, 50 Pa, at every sample up to 0.5 s.
#[test]
fn the_sealed_box_is_not_pressed_at_the_solver_tolerance() {
    let scene = common::shipped("taylor_green.toml");
    let mut w = World::new(&scene).unwrap();
    let background = 0.5 * scene.rest_density * U * U;
    for t in [0.1, 0.2, 0.3, 0.4, 0.5] {
        common::run_until(&mut w, t, |_| {});
        let p = w.frame_fields().unwrap().p;
        let mean = p.iter().map(|&p| p as f64).sum::<f64>() / p.len() as f64;
        println!("t {t} s: mean pressure {mean:.1} Pa");
        assert!(
            mean <= 10.0 * background,
            "mean pressure {mean:.1} Pa at t = {t} s, above ten times the vortex's {background} Pa"
        );
    }
}

/// Open defect (`cargo test --release -- --ignored`): the issue asks that plain IISPH's energy at
/// a fixed time not fall as dt is refined. At the default tolerance (0.1 %) it still does
/// (2026-12-20: E/E0 at 1 s 0.0907, 0.0641, 0.0357 at dt 5, 2.5, 1.25 ms): the larger steps keep
/// more because their projection stops further from convergence. At 0.01 % it happens not to
/// (0.0354, 0.0391, 0.0393), but the converged solve (0.001 % and 0.0005 %, 2026-12-23) falls
/// again: 0.0215, 0.0212, 0.0190 (docs/study.md, "The converged projection"). Measured
/// 2026-12-21: a colder warm start keeps more at every dt but still falls (p0 = 0: 0.0972,
/// 0.0795, 0.0532), and relaxing only the density drift the last solve did not predict changes
/// nothing (within 0.5 %): the error each step corrects is the last solve's residual. Particle
/// shifting (`solver.shifting` 4, 2026-12-23) keeps more at every dt but still falls: 0.1065,
/// 0.0974, 0.0636 (converged 0.0791, 0.0676, 0.0519).
#[test]
#[ignore = "open defect: at the default tolerance plain IISPH loses more energy at smaller dt (docs/study.md)"]
fn plain_energy_does_not_fall_as_dt_is_refined() {
    let kept: Vec<f64> = [0.005, 0.0025, 0.00125]
        .into_iter()
        .map(|dt| {
            let mut scene = common::shipped("taylor_green.toml");
            scene.solver.dt = Some(dt);
            let mut w = World::new(&scene).unwrap();
            let e0 = w.kinetic_energy();
            common::run_until(&mut w, 1.0, |_| {});
            w.kinetic_energy() / e0
        })
        .collect();
    println!("Taylor-Green, plain IISPH, E/E0 at 1 s for dt 5, 2.5, 1.25 ms: {kept:?}");
    assert!(
        kept.windows(2).all(|p| p[1] >= p[0]),
        "energy at 1 s falls as dt is refined: {kept:?}"
    );
}

/// Particle shifting (`solver.shifting`, `sim::shifting`) keeps the particles evenly arranged,
/// and with them the vortex that plain IISPH turns into particle noise. At A = 4 (measured
/// 2026-12-23): on the 20 d cell E/E0 at 1 s is 0.0974 against plain 0.0641 (analytic 0.1389);
/// on 6 d cells 0.0970 at 0.1 s against plain 0.0480 (analytic 0.1116). Asserted: more than plain
/// at every sample, never above the analytic decay, and on 6 d cells at least half of plain's
/// gap closed at 0.1 s (the target for the refinement on these cells; 77 % measured).
#[test]
fn shifting_keeps_the_vortex_below_the_viscous_decay() {
    for (cell, n, times) in [
        (20.0, 1, vec![0.25, 0.5, 0.75, 1.0]),
        (6.0, 4, vec![0.05, 0.1]),
    ] {
        let plain = taylor_green(cell, n, "none", 0.0, &times);
        let shifted = taylor_green_shifted(cell, n, "none", 0.0, 4.0, &times);
        for ((t, p), s) in times.iter().zip(&plain).zip(&shifted) {
            println!(
                "Taylor-Green {cell} d cells, t {t}: E/E0 plain {:.4}, shifting 4 {:.4} (analytic {:.4})",
                p.0, s.0, s.1
            );
        }
        for ((t, p), s) in times.iter().zip(&plain).zip(&shifted) {
            assert!(
                s.0 > p.0,
                "{cell} d, t {t} s: shifted {} <= plain {}",
                s.0,
                p.0
            );
            assert!(
                s.0 <= s.1,
                "{cell} d, t {t} s: shifted {} above the viscous decay {}",
                s.0,
                s.1
            );
        }
        if cell == 6.0 {
            let gap = closed_gap(&[plain, shifted]);
            println!(
                "Taylor-Green 6 d cells: shifting closes {:.1} % of the gap",
                100.0 * gap
            );
            assert!(gap >= 0.5);
        }
    }
}
