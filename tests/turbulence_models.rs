//! Turbulence models where methods fail: the Rankine refinement restores wake vorticity (rising
//! with beta) at the flow's energy, leaves fluid at rest at rest, returns a splash to rest like
//! plain IISPH and stays bounded under violent settings; micropolar particles spin at the
//! fluid's angular velocity.

use crate::common;
use rankine::sim::World;
use rankine::Vec3;

/// Mean and median |omega| (1/s) of the fluid in the wake box behind the hemisphere of
/// `scenes/river_hemisphere.toml`: x from just behind the dome, 1.05 m, to 1.6 m, before the
/// sink; the tunnel's full width; the water's depth, 0.3 m.
fn wake_vorticity(w: &mut World) -> (f64, f64) {
    let (lo, hi) = (Vec3::new(1.05, 0.0, 0.0), Vec3::new(1.6, 0.4, 0.3));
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
    (
        mags.iter().sum::<f64>() / mags.len() as f64,
        mags[mags.len() / 2],
    )
}

/// The river of `scenes/river_hemisphere.toml` under the Rankine refinement with core control
/// `beta` (0: plain IISPH).
fn river(beta: f64) -> World {
    river_every(beta, None)
}

/// [`river`] refined on every `interval`-th step (`turbulence.interval`; `None`: the default,
/// every 3rd).
fn river_every(beta: f64, interval: Option<u32>) -> World {
    let mut scene = common::shipped("river_hemisphere.toml");
    if beta == 0.0 {
        scene.turbulence.model = rankine::scene::TurbulenceModel::None;
    } else {
        scene.turbulence.interval = interval;
    }
    scene.turbulence.beta = beta;
    World::new(&scene).unwrap()
}

/// Mean and median wake vorticity ([`wake_vorticity`], 1/s) and the mean kinetic energy (J) of
/// the whole fluid, over samples every 0.1 s from 1.5 s (the river has reached the sink) to 3 s,
/// of the river at `beta`.
fn wake(beta: f64) -> (f64, f64, f64) {
    wake_of(river(beta))
}

/// [`wake`] of the world `w` (a river of [`river`] or [`river_potential`]).
fn wake_of(mut w: World) -> (f64, f64, f64) {
    let (mut means, mut medians, mut energies) = (Vec::new(), Vec::new(), Vec::new());
    for k in 0..=15 {
        common::run_until(&mut w, 1.5 + 0.1 * k as f64, |_| {});
        energies.push(w.kinetic_energy());
        let (mean, median) = wake_vorticity(&mut w);
        means.push(mean);
        medians.push(median);
    }
    let avg = |v: &[f64]| v.iter().sum::<f64>() / v.len() as f64;
    (avg(&means), avg(&medians), avg(&energies))
}

/// The river of [`river`] with the potential induction (`turbulence.induction = "potential"`),
/// declaring water's kinematic viscosity, 1e-6 m^2/s, as the physical one: the scene's
/// 0.01 m^2/s artificial viscosity keeps the flow stable, and its loss is what the refinement
/// restores (docs/study.md, "A non-local induction").
fn river_potential(beta: f64) -> World {
    let mut scene = common::shipped("river_hemisphere.toml");
    if beta == 0.0 {
        scene.turbulence.model = rankine::scene::TurbulenceModel::None;
    } else {
        scene.turbulence.induction = rankine::scene::Induction::Potential;
        scene.turbulence.physical_nu = Some(1e-6);
    }
    scene.turbulence.beta = beta;
    World::new(&scene).unwrap()
}

/// The wake acceptance with the potential induction (measured 2026-12-24, eighth session, its
/// sums in pass 2: mean wake |omega| 1.871 / 1.976 / 2.257 1/s at beta 0 / 0.6 / 1, +20.6 %,
/// median +31.2 %, mean kinetic energy 49.95 / 49.54 / 46.49 J, -6.9 %).
#[test]
fn potential_wake_vorticity_rises_with_beta_at_the_same_energy() {
    let betas = [0.0, 0.6, 1.0];
    let runs: Vec<(f64, f64, f64)> = betas.iter().map(|&b| wake_of(river_potential(b))).collect();
    assert_rises_with_beta(&betas, &runs);
}

/// The wake acceptance with the refinement's give-back on every step (`turbulence.interval =
/// 1`, Algorithm 1 as written; the default gives back every third step, docs/study.md, "The
/// refinement every k-th step").
#[test]
fn wake_vorticity_rises_with_beta_when_refined_every_step() {
    let betas = [0.0, 0.6, 1.0];
    let runs: Vec<(f64, f64, f64)> = betas
        .iter()
        .map(|&b| wake_of(river_every(b, Some(1))))
        .collect();
    assert_rises_with_beta(&betas, &runs);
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

/// Mean and median wake vorticity (1/s), averaged over samples every 0.01 s, while `w` runs
/// on from `t0` (s) for 0.3 s.
fn wake_segment(w: &mut World, t0: f64) -> (f64, f64) {
    let n = 30;
    let (mut mean, mut median) = (0.0, 0.0);
    for k in 1..=n {
        common::run_until(w, t0 + 0.01 * k as f64, |_| {});
        let (a, b) = wake_vorticity(w);
        mean += a / n as f64;
        median += b / n as f64;
    }
    (mean, median)
}

/// A fixed pseudo-random number in [-1, 1] for particle `i` and component `c` (a hash, so the
/// control below is the same in every run and at every thread count).
fn pseudo_random(i: usize, c: u64) -> rankine::Real {
    let mut h =
        (i as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15) ^ c.wrapping_mul(0xC2B2_AE3D_27D4_EB4F);
    h ^= h >> 29;
    h = h.wrapping_mul(0xBF58_476D_1CE4_E5B9);
    h ^= h >> 32;
    (h as f64 / u64::MAX as f64 * 2.0 - 1.0) as rankine::Real
}

/// Amplitude (m/s, per velocity component) of the control's random perturbation: 1e-4 m/s rms
/// over the three components, the size of beta 0.2's own correction (its velocity differs from
/// plain's by 8.4e-5 to 9.5e-5 m/s rms over the fluid after three refined steps from four of
/// the five states below, and by 4.1e-3 m/s from the one at 2.4 s; measured 2026-12-24).
const CONTROL_PERTURBATION: rankine::Real = 1e-4;

/// The rise with beta down to beta 0.2 (the sweep 0, 0.2, 0.6, 1), measured where the
/// flow's chaos cannot hide it: paired against plain IISPH from common states.
///
/// Beta 0.2 carries 4 % of beta 1's lattice gain (beta^2), and its rise in separate runs
/// (under 1 %) is within the spread that rounding alone gives this chaotic wake over 1.5-3 s
/// (0.5 % sd, docs/study.md). So the same window is cut into five 0.3 s segments; each starts
/// from the plain run's state at 1.5, 1.8, 2.1, 2.4 and 2.7 s and runs plain, at beta 0.2, 0.6
/// and 1, and a control: plain with every velocity perturbed at random by as much as beta 0.2
/// changes it ([`CONTROL_PERTURBATION`]), but in no particular direction. The control measures,
/// in the same test, how far a change of that size moves these averages by chaos alone; beta
/// 0.2's rise must be at least five times the control's deviations summed over the segments
/// (measured: 16.5 times for the mean, 32.6 for the median, docs/study.md).
#[test]
fn wake_vorticity_rises_from_beta_0_2_against_plain_from_the_same_states() {
    let betas = [0.2, 0.6, 1.0];
    let mut plain = river(0.0);
    let mut branches: Vec<World> = betas.iter().map(|&b| river(b)).collect();
    let mut control = river(0.0);
    // Sums over the segments: plain, beta 0.2, 0.6, 1; (mean, median).
    let mut sums = [(0.0, 0.0); 4];
    // The control's deviation from plain, |control - plain| summed over the segments.
    let mut noise = (0.0, 0.0);
    for t0 in [1.5, 1.8, 2.1, 2.4, 2.7] {
        common::run_until(&mut plain, t0, |_| {});
        let start = plain.state().clone();
        let mut seg = Vec::new();
        for b in &mut branches {
            b.restore(start.clone()).unwrap();
            seg.push(wake_segment(b, t0));
        }
        let mut perturbed = start.clone();
        for (i, v) in perturbed.fluid.v.iter_mut().enumerate() {
            *v += Vec3::new(
                pseudo_random(i, 0),
                pseudo_random(i, 1),
                pseudo_random(i, 2),
            ) * CONTROL_PERTURBATION;
        }
        control.restore(perturbed).unwrap();
        let ctl = wake_segment(&mut control, t0);
        seg.insert(0, wake_segment(&mut plain, t0));
        noise.0 += (ctl.0 - seg[0].0).abs();
        noise.1 += (ctl.1 - seg[0].1).abs();
        let rel = |x: (f64, f64)| {
            (
                100.0 * (x.0 / seg[0].0 - 1.0),
                100.0 * (x.1 / seg[0].1 - 1.0),
            )
        };
        let (b02, b06, b1, c) = (rel(seg[1]), rel(seg[2]), rel(seg[3]), rel(ctl));
        println!(
            "river wake from {t0} s for 0.3 s: plain mean / median |omega| {:.4} / {:.4} 1/s; beta 0.2 {:+.3} / {:+.3} %, beta 0.6 {:+.3} / {:+.3} %, beta 1 {:+.3} / {:+.3} %, control {:+.4} / {:+.4} %",
            seg[0].0, seg[0].1, b02.0, b02.1, b06.0, b06.1, b1.0, b1.1, c.0, c.1
        );
        // Beta 0.2 keeps more than plain in every segment, not only on average.
        assert!(
            seg[1].0 > seg[0].0 && seg[1].1 > seg[0].1,
            "from {t0} s beta 0.2 kept no more wake vorticity than plain: {:?} vs {:?}",
            seg[1],
            seg[0]
        );
        for (s, x) in sums.iter_mut().zip(&seg) {
            s.0 += x.0;
            s.1 += x.1;
        }
    }
    for k in 1..4 {
        assert!(
            sums[k].0 > sums[k - 1].0 && sums[k].1 > sums[k - 1].1,
            "wake vorticity did not rise from the {}th to the {}th of beta 0, 0.2, 0.6, 1: {:?}",
            k,
            k + 1,
            sums
        );
    }
    let rise = (sums[1].0 - sums[0].0, sums[1].1 - sums[0].1);
    println!(
        "over the five segments: beta 0.2 rise {:.3e} / {:.3e} 1/s, control deviation {:.3e} / {:.3e} 1/s (mean / median, summed)",
        rise.0, rise.1, noise.0, noise.1
    );
    assert!(
        rise.0 >= 5.0 * noise.0 && rise.1 >= 5.0 * noise.1,
        "beta 0.2's rise {rise:?} is not clear of the control's deviation {noise:?}"
    );
}

/// Kinetic energy (J) of `scenes/hydrostatic.toml` after 2 s, plain or with the refinement at
/// beta 1.
fn column_energy(model: rankine::scene::TurbulenceModel) -> f64 {
    column_energy_with(model, rankine::scene::Induction::Sum)
}

/// [`column_energy`] with the refinement's `induction`.
fn column_energy_with(
    model: rankine::scene::TurbulenceModel,
    induction: rankine::scene::Induction,
) -> f64 {
    column_energy_every(model, induction, None)
}

/// [`column_energy_with`] refined on every `interval`-th step (`turbulence.interval`; `None`:
/// the default).
fn column_energy_every(
    model: rankine::scene::TurbulenceModel,
    induction: rankine::scene::Induction,
    interval: Option<u32>,
) -> f64 {
    common::column_energy_after_2_s(|scene| {
        scene.turbulence.model = model;
        scene.turbulence.beta = 1.0;
        scene.turbulence.induction = induction;
        scene.turbulence.interval = interval;
    })
}

#[test]
fn a_column_at_rest_stays_at_rest_with_refinement() {
    use rankine::scene::TurbulenceModel;
    let plain = column_energy(TurbulenceModel::None);
    let refined = column_energy(TurbulenceModel::Rankine);
    let potential = column_energy_with(
        TurbulenceModel::Rankine,
        rankine::scene::Induction::Potential,
    );
    let every_step = column_energy_every(
        TurbulenceModel::Rankine,
        rankine::scene::Induction::Sum,
        Some(1),
    );
    println!("hydrostatic column after 2 s: kinetic energy {plain:.3e} J plain, {refined:.3e} J with the refinement at beta 1 (every 3rd step, the default), {potential:.3e} J with its potential induction, {every_step:.3e} J refined every step");
    // The bound: settling noise at most 3x plain's (the restoring vector sign pumped
    // this column to 0.12 J).
    for e in [refined, potential, every_step] {
        assert!(e <= 3.0 * plain, "refined {e} J vs plain {plain} J");
    }
}

/// Largest fluid speed (m/s) over the first second of the reference dam break.
fn dam_break_peak_speed(
    model: rankine::scene::TurbulenceModel,
    induction: rankine::scene::Induction,
) -> f64 {
    dam_break_peak_speed_every(model, induction, None)
}

/// [`dam_break_peak_speed`] refined on every `interval`-th step (`turbulence.interval`;
/// `None`: the default).
fn dam_break_peak_speed_every(
    model: rankine::scene::TurbulenceModel,
    induction: rankine::scene::Induction,
    interval: Option<u32>,
) -> f64 {
    dam_break_peak_speed_with(
        rankine::scene::SolverKind::Iisph,
        model,
        induction,
        interval,
    )
}

/// [`dam_break_peak_speed_every`] under the pressure solver `kind`.
fn dam_break_peak_speed_with(
    kind: rankine::scene::SolverKind,
    model: rankine::scene::TurbulenceModel,
    induction: rankine::scene::Induction,
    interval: Option<u32>,
) -> f64 {
    let mut scene = common::shipped("dam_break.toml");
    scene.solver.kind = kind;
    scene.turbulence.model = model;
    scene.turbulence.beta = 1.0;
    scene.turbulence.induction = induction;
    scene.turbulence.interval = interval;
    let mut w = World::new(&scene).unwrap();
    let mut vmax: f64 = 0.0;
    common::run_until(&mut w, 1.0, |w| {
        vmax = vmax.max(rankine::sim::diagnostics::max_speed(&w.state().fluid.v))
    });
    vmax
}

/// The same under DFSPH with the potential induction: its pair sums are taken in pass 2 of the
/// neighbour build, before the divergence solve changes the velocities, and only the vorticity
/// is summed again after it (measured 2026-12-24, eighth session: 7.22 m/s over 1 s at beta 1
/// against 7.09 m/s plain).
/// Bound as above: within twice plain DFSPH's largest speed.
#[test]
fn dfsph_dam_break_with_the_potential_at_beta_one_is_stable() {
    use rankine::scene::{Induction, SolverKind, TurbulenceModel};
    let peak =
        |model| dam_break_peak_speed_with(SolverKind::Dfsph, model, Induction::Potential, None);
    let (plain, potential) = (peak(TurbulenceModel::None), peak(TurbulenceModel::Rankine));
    println!("DFSPH dam break over 1 s: largest speed {plain:.2} m/s plain, {potential:.2} m/s with the potential induction at beta 1");
    assert!(
        potential < 2.0 * plain,
        "beta 1 reached {potential} m/s, plain DFSPH {plain} m/s"
    );
}

#[test]
fn dam_break_at_beta_one_is_stable_without_a_limiter() {
    use rankine::scene::Induction;
    use rankine::scene::TurbulenceModel;
    let plain = dam_break_peak_speed(TurbulenceModel::None, Induction::Sum);
    let refined = dam_break_peak_speed(TurbulenceModel::Rankine, Induction::Sum);
    let potential = dam_break_peak_speed(TurbulenceModel::Rankine, Induction::Potential);
    let every_step = dam_break_peak_speed_every(TurbulenceModel::Rankine, Induction::Sum, Some(1));
    println!("dam break over 1 s: largest speed {plain:.2} m/s plain, {refined:.2} m/s at beta 1 (every 3rd step, the default), {potential:.2} m/s with the potential induction, {every_step:.2} m/s refined every step");
    // An amplifying feedback grows without bound (the old operator's alternating-sign blow-up
    // reached 700 1/s vorticity, BENCHMARKS.md); a stable refinement may make splashes livelier
    // but keeps them of the flow's own speed: within twice plain IISPH's.
    for v in [refined, potential, every_step] {
        assert!(v < 2.0 * plain, "beta 1 reached {v} m/s, plain {plain} m/s");
    }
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
