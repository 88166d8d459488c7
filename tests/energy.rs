//! Energy: a sloshing closed tank with the Rankine refinement at its strongest (beta 1) comes to
//! rest. The refinement gives back at most beta^2 of what each step dissipated, so it must not
//! sustain the motion: the kinetic energy at the end is below 1e-4 of its peak (the issue's
//! bound), as without refinement. (An earlier dissipated-magnitude variant, without the lattice
//! bound on the core, pumped this tank to 27 % of its peak after 8 s: this test caught it.)

use crate::common;
use rankine::sim::World;

fn slosh(model: &str) -> (f64, f64, f64) {
    let scene = common::scene(&format!(
        "particle_radius = 0.0075\n[output]\nend_time = 8.0\n[turbulence]\nmodel = \"{model}\"\nbeta = 1.0\n\
         [[fluid]]\nshape = \"box\"\nmin = [0, 0, 0]\nmax = [0.15, 0.09, 0.2]\n\
         [[boundary]]\nshape = \"container\"\nmin = [0, 0, 0]\nmax = [0.4, 0.09, 0.3]\n"
    ));
    let mut world = World::new(&scene).expect("world");
    let (mut peak, mut peak_t) = (0.0f64, 0.0);
    let end = scene.output.end_time;
    while world.time() < end - 1e-9 {
        world.step(end - world.time()).expect("stable");
        let ke = world.kinetic_energy();
        if ke > peak {
            peak = ke;
            peak_t = world.time();
        }
    }
    (peak, peak_t, world.kinetic_energy())
}

#[test]
fn sloshing_tank_with_refinement_comes_to_rest() {
    let (peak, t_peak, end) = slosh("rankine");
    let (peak0, _, end0) = slosh("none");
    println!(
        "sloshing: rankine peak {peak:.4} J at {t_peak:.2} s, end {end:.2e} J ({:.3} % of peak); none peak {peak0:.4} J, end {end0:.2e} J ({:.3} %)",
        100.0 * end / peak,
        100.0 * end0 / peak0
    );
    for (e, p, what) in [(end, peak, "with"), (end0, peak0, "without")] {
        assert!(
            p > 0.0 && e < 1e-4 * p,
            "{what} refinement the kinetic energy at the end is {:.4} % of its peak",
            100.0 * e / p
        );
    }
}

#[test]
fn stats_energies_are_consistent_and_total_energy_never_grows() {
    // A small dam break without refinement: stats.csv's total energy (kinetic + potential; the
    // rotational column is the particles' share of the kinetic energy, not an extra degree of
    // freedom, outside micropolar SPH) may only fall, as viscosity and the pressure solve dissipate; it may rise by
    // no more than the elastic energy the 0.1 % compression tolerance can store (bounded here by
    // 0.1 % of the potential energy drop from the initial state). The columns must add up.
    let dir = common::tempdir();
    let scene = common::write(
        dir.path(),
        "dam.toml",
        "particle_radius = 0.01\n[output]\nfps = 20\nend_time = 1.0\n\
         [[fluid]]\nshape = \"box\"\nmin = [0, 0, 0]\nmax = [0.2, 0.2, 0.3]\n\
         [[boundary]]\nshape = \"container\"\nmin = [0, 0, 0]\nmax = [0.6, 0.2, 0.4]\n",
    );
    let out = dir.path().join("cache");
    let o = common::simulate(&scene, &out, &[]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let text = std::fs::read_to_string(out.join("stats.csv")).unwrap();
    let header: Vec<&str> = text.lines().next().unwrap().split(',').collect();
    let col = |name: &str| header.iter().position(|h| *h == name).unwrap();
    let rows: Vec<Vec<f64>> = text
        .lines()
        .skip(1)
        .map(|l| l.split(',').map(|v| v.parse::<f64>().unwrap()).collect())
        .collect();
    let (ke, pot, tot) = (
        col("kinetic_energy"),
        col("potential_energy"),
        col("total_energy"),
    );
    // The rotational column stays in the contract, as a diagnostic outside the total.
    assert!(header.contains(&"rotational_energy"));
    let e0 = rows[0][tot];
    let drop = rows[0][pot] - rows.iter().map(|r| r[pot]).fold(f64::INFINITY, f64::min);
    let mut worst_rise: f64 = 0.0;
    for w in rows.windows(2) {
        worst_rise = worst_rise.max(w[1][tot] - w[0][tot]);
    }
    for r in &rows {
        assert!((r[ke] + r[pot] - r[tot]).abs() <= 1e-6 * r[tot].abs().max(1.0));
        assert!(r[col("vorticity_p99")] >= 0.0 && r[col("vorticity_mean")] >= 0.0);
    }
    // The energy budget: the stages' work over each frame adds up to the frame's kinetic energy
    // change (no nozzles, sinks or leak corrections here), to the printed precision (ten
    // significant digits) of the columns.
    let (wr, wf, wp) = (
        col("refinement_work"),
        col("force_work"),
        col("pressure_work"),
    );
    let ke_max = rows.iter().map(|r| r[ke]).fold(0.0, f64::max);
    for w in rows.windows(2) {
        let change = w[1][ke] - w[0][ke];
        let budget = w[1][wr] + w[1][wf] + w[1][wp];
        assert!(
            (change - budget).abs() <= 1e-8 * ke_max,
            "frame {}: kinetic energy changed by {change} J, the stages' work adds to {budget} J",
            w[1][0]
        );
        assert_eq!(w[1][wr], 0.0, "no refinement in this scene");
    }
    let last = rows.last().unwrap();
    println!(
        "energy columns: total {e0:.4} J -> {:.4} J, potential drop {drop:.4} J, largest rise between frames {worst_rise:.2e} J, vorticity mean {:.3} 1/s p99 {:.3} 1/s at the end",
        last[tot],
        last[col("vorticity_mean")],
        last[col("vorticity_p99")]
    );
    // Initial potential energy against M g z_cm of the column: M = rho0 V to within the
    // lattice kernel sum's deviation from 1/(2r)^3 (under 1 %), centre of mass at half height.
    let mass_total = 1000.0 * 0.2 * 0.2 * 0.3;
    assert!((rows[0][pot] / (mass_total * 9.81 * 0.15) - 1.0).abs() < 0.01);
    assert!(
        worst_rise <= 1e-3 * drop,
        "total energy grew by {worst_rise} J"
    );
    assert!(last[tot] < e0, "no energy was dissipated");
}

/// The energy budget under DFSPH (its divergence solve counts in the pressure stage), with the
/// impact guard (a retaken step reports only the attempt it kept) and the refinement on: every
/// step's stage works add up to its kinetic energy change. Both are differences of the same
/// deterministic f64 sums, so only rounding separates them (bound: 1e-9 of the peak energy).
#[test]
fn the_energy_budget_adds_up_under_dfsph_with_retakes_and_refinement() {
    let scene = common::scene(
        "particle_radius = 0.01\n[output]\nend_time = 0.6\n\
         [solver]\nkind = \"dfsph\"\nmax_compression = 0.015\n\
         [turbulence]\nmodel = \"rankine\"\nbeta = 1.0\n\
         [[fluid]]\nshape = \"box\"\nmin = [0, 0, 0]\nmax = [0.2, 0.2, 0.3]\n\
         [[boundary]]\nshape = \"container\"\nmin = [0, 0, 0]\nmax = [0.6, 0.2, 0.4]\n",
    );
    let mut world = World::new(&scene).expect("world");
    let (mut retaken, mut refined, mut ke_max, mut worst) = (0, 0, 0.0f64, 0.0f64);
    while world.time() < 0.6 - 1e-9 {
        let before = world.kinetic_energy();
        let corrections = world.state().leak_corrections;
        let r = world.step(0.6 - world.time()).expect("stable");
        let after = world.kinetic_energy();
        ke_max = ke_max.max(after);
        retaken += usize::from(r.retakes > 0);
        refined += usize::from(r.work.refinement != 0.0);
        if world.state().leak_corrections == corrections {
            let w = r.work;
            worst = worst.max((after - before - (w.refinement + w.forces + w.pressure)).abs());
        }
    }
    println!(
        "DFSPH budget: {retaken} steps retaken, {refined} refined, largest mismatch {worst:.2e} J of a peak {ke_max:.4} J"
    );
    assert!(
        retaken > 0,
        "no step was retaken: the retake path went untested"
    );
    assert!(refined > 0, "the refinement did no work");
    assert!(
        worst <= 1e-9 * ke_max,
        "the stage works miss the energy change by {worst} J"
    );
}

/// The first finding: the old refinement was a net damper (in the reference dam break
/// it removed 4.7 J over 0.6 s at beta 0.6, 7 % of what the steps dissipated). The refinement
/// must give energy back, and never more than the steps dissipated: over the first 0.5 s of
/// `scenes/dam_break.toml` as shipped (beta 0.6) its work is positive, and the total energy
/// (kinetic + potential) still falls.
#[test]
fn the_refinement_gives_back_part_of_what_the_dam_break_dissipates() {
    let scene = common::shipped("dam_break.toml");
    assert_eq!(
        scene.turbulence.model,
        rankine::scene::TurbulenceModel::Rankine
    );
    let mut world = World::new(&scene).expect("world");
    let total = |w: &mut World| w.kinetic_energy() + w.frame_energy().expect("energies").potential;
    let e0 = total(&mut world);
    let (mut refinement, mut forces, mut pressure) = (0.0, 0.0, 0.0);
    let (mut steps, mut taking) = (0, 0);
    while world.time() < 0.5 - 1e-9 {
        let work = world.step(0.5 - world.time()).expect("stable").work;
        refinement += work.refinement;
        forces += work.forces;
        pressure += work.pressure;
        steps += 1;
        taking += usize::from(work.refinement < 0.0);
    }
    let e1 = total(&mut world);
    // Dissipated by the steps without the refinement's share: E0 - E1 + W_refinement.
    let dissipated = e0 - e1 + refinement;
    let beta = scene.turbulence.beta;
    println!(
        "dam break to 0.5 s, beta {}: refinement work {refinement:.3} J ({taking} of {steps} steps negative), forces {forces:.3} J (gravity included), pressure {pressure:.3} J; total energy {e0:.3} -> {e1:.3} J; dissipated {dissipated:.3} J, given back {:.1} %",
        scene.turbulence.beta,
        100.0 * refinement / dissipated
    );
    assert!(refinement > 0.0, "the refinement removed {} J", -refinement);
    assert!(e1 < e0, "total energy grew from {e0} to {e1} J");
    // The lattice gain bound (src/sim/turbulence/rankine: g <= beta^2 per mode, the test
    // `gain` checks it) caps what it gives back at beta^2 of the dissipation.
    assert!(
        refinement <= beta * beta * dissipated,
        "gave back {refinement} J, more than beta^2 of the {dissipated} J dissipated"
    );
}

/// Kinetic energy (J) after `t` s of a 0.3 m disc of fluid, 3 particles thick, spinning rigidly
/// at 3 rad/s in weightlessness, with turbulence model `model`.
fn spinning_disc(model: &str, t: f64) -> (f64, f64) {
    let mut w = common::spinning_disc(&format!("model = \"{model}\"\nepsilon = 0.05"));
    let e0 = w.kinetic_energy();
    common::run_until(&mut w, t, |_| {});
    (e0, w.kinetic_energy())
}

#[test]
fn vorticity_confinement_spins_a_vortex_up_not_down() {
    // Macklin & Mueller's confinement pushes along N x omega with N towards stronger
    // vorticity: around a spinning disc (|omega| falls off at its rim) that is the direction of
    // rotation, so the disc must end with more kinetic energy than plain SPH. The reversed sign
    // found in a peer's code would end with less.
    let (e0, plain) = spinning_disc("none", 0.3);
    let (_, confined) = spinning_disc("vorticity_confinement", 0.3);
    println!(
        "spinning disc: kinetic energy {e0:.5} J at start, {plain:.5} J plain, {confined:.5} J with confinement (epsilon 0.05 m/s) after 0.3 s"
    );
    assert!(confined > plain, "confinement slowed the vortex");
    assert!(plain <= e0 * 1.001, "plain SPH gained energy");
}
