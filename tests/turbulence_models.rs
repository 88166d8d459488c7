//! Turbulence models where methods fail: the Rankine refinement restores wake vorticity (rising
//! with beta) at the flow's energy, leaves fluid at rest at rest, returns a splash to rest like
//! plain IISPH and stays bounded under violent settings; micropolar particles spin at the
//! fluid's angular velocity.

use crate::common;
use rankine::sim::World;
use rankine::Vec3;

/// Mean and median |omega| (1/s) of the fluid in the wake box behind the hemisphere of
/// `scenes/river_hemisphere.toml` (x from just behind the dome, 1.05 m, to 1.6 m, before the
/// sink; the tunnel's full width; the water's depth, 0.3 m), and the mean kinetic energy (J) of
/// the whole fluid, over samples every 0.1 s from 1.5 s (the river has reached the sink) to 3 s,
/// under the Rankine refinement with core control `beta` (0: plain IISPH).
fn wake(beta: f64) -> (f64, f64, f64) {
    let mut scene = common::shipped("river_hemisphere.toml");
    if beta == 0.0 {
        scene.turbulence.model = rankine::scene::TurbulenceModel::None;
    }
    scene.turbulence.beta = beta;
    let mut w = World::new(&scene).unwrap();
    let (lo, hi) = (Vec3::new(1.05, 0.0, 0.0), Vec3::new(1.6, 0.4, 0.3));
    let (mut means, mut medians, mut energies) = (Vec::new(), Vec::new(), Vec::new());
    for k in 0..=15 {
        common::run_until(&mut w, 1.5 + 0.1 * k as f64, |_| {});
        energies.push(w.kinetic_energy());
        let f = w.frame_fields().unwrap();
        let mut mags: Vec<f64> =
            f.x.iter()
                .zip(f.omega)
                .filter(|(x, _)| x.cmpge(lo).all() && x.cmple(hi).all())
                .map(|(_, o)| o.length() as f64)
                .collect();
        assert!(
            mags.len() > 100,
            "only {} particles in the wake box",
            mags.len()
        );
        mags.sort_by(f64::total_cmp);
        means.push(mags.iter().sum::<f64>() / mags.len() as f64);
        medians.push(mags[mags.len() / 2]);
    }
    let avg = |v: &[f64]| v.iter().sum::<f64>() / v.len() as f64;
    (avg(&means), avg(&medians), avg(&energies))
}

/// The acceptance on the river wake, at beta 0, 0.6 and 1: mean and median wake
/// vorticity rise strictly, beta 1 at least +15 % over plain at a kinetic energy within 10 %.
#[test]
fn wake_vorticity_rises_with_beta_at_the_same_energy() {
    let betas = [0.0, 0.6, 1.0];
    let runs: Vec<(f64, f64, f64)> = betas.iter().map(|&b| wake(b)).collect();
    assert_rises_with_beta(&betas, &runs);
}

fn assert_rises_with_beta(betas: &[f64], runs: &[(f64, f64, f64)]) {
    for (b, (mean, median, e)) in betas.iter().zip(runs) {
        println!("river wake, beta {b}: mean |omega| {mean:.3} 1/s, median {median:.3} 1/s, mean kinetic energy {e:.3} J");
    }
    for k in 1..betas.len() {
        assert!(
            runs[k].0 > runs[k - 1].0,
            "mean wake vorticity fell from beta {} to {}",
            betas[k - 1],
            betas[k]
        );
        assert!(
            runs[k].1 > runs[k - 1].1,
            "median wake vorticity fell from beta {} to {}",
            betas[k - 1],
            betas[k]
        );
    }
    let (plain, full) = (runs[0], runs[betas.len() - 1]);
    // The bound: beta 1 at least +15 % wake vorticity over plain ...
    assert!(
        full.0 >= 1.15 * plain.0,
        "beta 1 mean wake vorticity only {:.1} % over plain",
        100.0 * (full.0 / plain.0 - 1.0)
    );
    // ... while the refinement restores vorticity, it does not drive the flow: energy within 10 %.
    assert!(
        (full.2 / plain.2 - 1.0).abs() <= 0.1,
        "kinetic energy {} J vs plain {} J",
        full.2,
        plain.2
    );
}

/// Open defect (`cargo test --release -- --ignored`): the same with beta 0.2 in the sweep, as the
/// issue asks. At beta 0.2 the peak lattice gain is 0.04, and the expected rise (+0.2 % measured
/// once) is below this chaotic flow's sensitivity to rounding: the same physics with the refined
/// curl summed in another order gave 1.8748 and then 1.858 1/s against plain's 1.871 (2026-12-16).
/// Measured on an ensemble of four runs that differ from plain only in rounding (2026-12-21,
/// docs/study.md): their mean wake vorticity spreads by 0.5 % (sd) over this window and over
/// windows up to 6 s long, and beta 0.2 lies 0 to 3.5 sd above them (0.03 sd in this window).
#[test]
#[ignore = "open defect: at beta 0.2 the wake rise is below the flow's rounding sensitivity (docs/study.md)"]
fn wake_vorticity_rises_already_at_beta_0_2() {
    let betas = [0.0, 0.2, 0.6, 1.0];
    let runs: Vec<(f64, f64, f64)> = betas.iter().map(|&b| wake(b)).collect();
    assert_rises_with_beta(&betas, &runs);
}

/// Kinetic energy (J) of `scenes/hydrostatic.toml` after 2 s, plain or with the refinement at
/// beta 1.
fn column_energy(model: rankine::scene::TurbulenceModel) -> f64 {
    common::column_energy_after_2_s(|scene| {
        scene.turbulence.model = model;
        scene.turbulence.beta = 1.0;
    })
}

#[test]
fn a_column_at_rest_stays_at_rest_with_refinement() {
    use rankine::scene::TurbulenceModel;
    let plain = column_energy(TurbulenceModel::None);
    let refined = column_energy(TurbulenceModel::Rankine);
    println!("hydrostatic column after 2 s: kinetic energy {plain:.3e} J plain, {refined:.3e} J with the refinement at beta 1");
    // The bound: settling noise at most 3x plain's (the restoring vector sign pumped
    // this column to 0.12 J).
    assert!(
        refined <= 3.0 * plain,
        "refined {refined} J vs plain {plain} J"
    );
}

/// Largest fluid speed (m/s) over the first second of the reference dam break.
fn dam_break_peak_speed(model: rankine::scene::TurbulenceModel) -> f64 {
    let mut scene = common::shipped("dam_break.toml");
    scene.turbulence.model = model;
    scene.turbulence.beta = 1.0;
    let mut w = World::new(&scene).unwrap();
    let mut vmax: f64 = 0.0;
    common::run_until(&mut w, 1.0, |w| {
        vmax = vmax.max(rankine::sim::diagnostics::max_speed(&w.state().fluid.v))
    });
    vmax
}

#[test]
fn dam_break_at_beta_one_is_stable_without_a_limiter() {
    use rankine::scene::TurbulenceModel;
    let plain = dam_break_peak_speed(TurbulenceModel::None);
    let refined = dam_break_peak_speed(TurbulenceModel::Rankine);
    println!("dam break over 1 s: largest speed {plain:.2} m/s plain, {refined:.2} m/s at beta 1");
    // An amplifying feedback grows without bound (the old operator's alternating-sign blow-up
    // reached 700 1/s vorticity, BENCHMARKS.md); a stable refinement may make splashes livelier
    // but keeps them of the flow's own speed: within twice plain IISPH's.
    assert!(
        refined < 2.0 * plain,
        "beta 1 reached {refined} m/s, plain {plain} m/s"
    );
}

/// Kinetic energy at the end of the coarse blocks_fall scene (r = 2 cm) under `model`/`beta`,
/// and whether every step stayed finite.
fn blocks_end_energy(model: &str, beta: f64) -> (f64, f64) {
    let mut scene = common::shipped("blocks_fall.toml").with_resolution(0.5);
    scene.turbulence.model = match model {
        "none" => rankine::scene::TurbulenceModel::None,
        _ => rankine::scene::TurbulenceModel::Rankine,
    };
    scene.turbulence.beta = beta;
    let mut w = World::new(&scene).unwrap();
    let mut peak: f64 = 0.0;
    common::run_until(&mut w, 3.0, |w| peak = peak.max(w.kinetic_energy()));
    let end = w.kinetic_energy();
    assert!(end.is_finite());
    (end, peak)
}

#[test]
fn falling_blocks_return_to_rest_with_refinement() {
    let (iisph, iisph_peak) = blocks_end_energy("none", 0.0);
    let (b06, b06_peak) = blocks_end_energy("rankine", 0.6);
    let (b1, b1_peak) = blocks_end_energy("rankine", 1.0);
    println!(
        "blocks fall (r = 2 cm), kinetic energy at 3 s (peak): IISPH {iisph:.4} J ({iisph_peak:.3}), Rankine beta 0.6 {b06:.4} J ({b06_peak:.3}), beta 1 {b1:.4} J ({b1_peak:.3})"
    );
    // The splash settles: the end energy is a small fraction of the impact's peak ...
    for (e, p) in [(iisph, iisph_peak), (b06, b06_peak), (b1, b1_peak)] {
        assert!(e < 0.1 * p, "the fluid did not settle: {e} J of {p} J");
    }
    // ... and with the refinement within a factor of 1.5 of plain IISPH's (the refinement gives
    // back a part of what each step dissipated, so it can only slow the decay, not reverse it).
    for e in [b06, b1] {
        assert!(
            e < 1.5 * iisph,
            "refined end energy {e} J vs IISPH {iisph} J"
        );
    }
}

#[test]
fn violent_settings_stay_bounded() {
    // CFL factor 1, beta 1, and a stick stirring at twice the scene's speed (6.3 rad/s about a
    // pivot 0.18 m away: 1.1 m/s), coarse (r = 2 cm), over the whole stirring phase.
    let mut text = std::fs::read_to_string(common::shipped_path("stirring_stick.toml")).unwrap();
    text = text.replace("3.14159265]", "6.2831853]");
    let mut scene = rankine::scene::parse(&text, &common::shipped_path("stirring_stick.toml"))
        .unwrap()
        .with_resolution(0.5);
    scene.base_dir = common::shipped_path("").to_path_buf();
    scene.solver.cfl_factor = 1.0;
    scene.turbulence.model = rankine::scene::TurbulenceModel::Rankine;
    scene.turbulence.beta = 1.0;
    let mut w = World::new(&scene).unwrap();
    let mut vmax: f64 = 0.0;
    common::run_until(&mut w, 4.0, |w| {
        vmax = vmax.max(rankine::sim::diagnostics::max_speed(&w.state().fluid.v))
    });
    let g_speed = (2.0 * 9.81 * 0.25f64).sqrt();
    println!("violent stirring: largest fluid speed {vmax:.2} m/s over 4 s");
    // Bounded: no faster than the stick's tip plus a free fall over the tank's water depth,
    // twice over (splashes off the stick).
    assert!(vmax < 2.0 * (1.2 + g_speed), "fluid reached {vmax} m/s");
}

#[test]
fn micropolar_spin_follows_the_vorticity() {
    // A disc spinning rigidly at 3 rad/s (vorticity +6 1/s about z), spin w = 0 at the start.
    // One step of Bender et al.'s spin equation from w = 0 leaves only the source term,
    // w_i = dt (1/Theta) nu_t omega_i: the spin turns with the flow (sign) at the rate the
    // parameters give (magnitude). 1e-3: float rounding of the curl sums.
    let mut w = common::spinning_disc(
        "model = \"micropolar\"\nnu_t = 0.1\ninverse_inertia = 20.0\nzeta = 0.01",
    );
    let f = w.frame_fields().unwrap();
    let expected: Vec<f64> = f.omega.iter().map(|o| o.z as f64).collect();
    let x0: Vec<Vec3> = f.x.to_vec();
    let rep = w.step(1e-3).unwrap();
    // Particles keep their order within a step unless the z-sort moves them: match by position.
    let f = &w.state().fluid;
    let (mut got, mut want) = (0.0, 0.0);
    for (i, x) in f.x.iter().enumerate() {
        if x.x.hypot(x.y) < 0.1 {
            let j = x0
                .iter()
                .enumerate()
                .min_by(|a, b| (*a.1 - *x).length().total_cmp(&(*b.1 - *x).length()))
                .unwrap()
                .0;
            got += f.spin[i].z as f64;
            want += rep.dt * 20.0 * 0.1 * expected[j];
        }
    }
    println!("micropolar first step: interior spin sum {got:.5} rad/s, source term {want:.5} rad/s (dt {:.2e} s)", rep.dt);
    assert!(want > 0.0);
    assert!((got / want - 1.0).abs() < 1e-3, "spin {got} vs {want}");
}
