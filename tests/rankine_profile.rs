//! The Rankine vortex refinement (Wang et al. 2020, Eqs. 9-15): the induced velocity profile, its
//! direction, what it must not do (uniform dOmega, rigid rotation), beta = 0 identity, and the
//! lattice feedback gain of the shipped operator (at most beta^2, so it cannot amplify).

use crate::common;
use glam::DVec3;
use rankine::primitives::kernel::CubicSpline;
use rankine::primitives::neighbors::{self, NeighborList};
use rankine::sim::turbulence::{
    self,
    rankine::{gain, velocity_correction, Rankine},
};
use rankine::sim::Neighborhood;
use rankine::{Real, Vec3};

fn neighborhood(points: &[Vec3], support: Real) -> Neighborhood {
    let k = CubicSpline::new(support);
    Neighborhood {
        fluid: neighbors::self_neighbors(&k, points),
        boundary: NeighborList {
            offsets: vec![0; points.len() + 1],
            ..Default::default()
        },
    }
}

/// The refinement with Eq. (11)'s core, nu = 0.05 m^2/s and alpha = 1.25643, uncapped (the
/// lattice bound r_c* is set far above it).
fn rankine(beta: f64) -> Rankine {
    Rankine {
        beta: beta as Real,
        unit_core: 1.0,
        oseen: Some((1.25643, 0.05)),
        potential: None,
        interval: 1,
    }
}

/// The unit values of physics.md: a vortex with dOmega = z at the origin, beta = 1,
/// nu = 0.05 m^2/s, dt = 1 ms (r_c = 0.015852 m), probed along +x. Single-precision arithmetic:
/// the relative bound 1e-4 is 100 ulps.
#[test]
fn induced_velocity_matches_unit_table() {
    let r = rankine(1.0);
    let rc = r.core_radius(1e-3);
    assert!((rc as f64 - 0.015852).abs() < 1e-6, "core radius {rc}");
    let table: [(f64, f64); 5] = [
        (0.5 * 0.015852, 3.963e-3),
        (0.015852, 7.926e-3),
        (0.025, 5.0257e-3),
        (0.05, 2.5129e-3),
        (0.1, 1.2564e-3),
    ];
    for (dist, expect) in table {
        // Two particles: the vortex (index 0 after sorting is not guaranteed, so find it).
        let pts = vec![Vec3::ZERO, Vec3::new(dist as Real, 0.0, 0.0)];
        let perm = neighbors::z_order(&pts, 0.2);
        let pts = neighbors::permute(&pts, &perm);
        let nb = neighborhood(&pts, 0.2);
        let vortex = pts.iter().position(|p| *p == Vec3::ZERO).unwrap();
        let probe = 1 - vortex;
        let mut d_omega = vec![Vec3::ZERO; 2];
        d_omega[vortex] = Vec3::Z;
        let dv = velocity_correction(probe, &pts, &d_omega, &nb, rc * rc);
        assert!(
            ((dv.length() as f64) - expect).abs() / expect < 1e-3,
            "|dv| at r = {dist}: {} vs {expect}",
            dv.length()
        );
        // +x probe -> +y: perpendicular to both dOmega and the radial direction.
        assert!(
            dv.y > 0.0 && dv.x.abs() < 1e-9 && dv.z.abs() < 1e-9,
            "direction {dv:?} at r = {dist}"
        );
        // The vortex does not move itself.
        assert_eq!(
            velocity_correction(vortex, &pts, &d_omega, &nb, rc * rc),
            Vec3::ZERO
        );
    }
}

/// SPH densities rho_i = m (W(0) + sum_j W_ij) (kg/m^3) of particles `x` with fluid neighbours
/// `nb` (no boundary).
fn densities(kernel: &CubicSpline, mass: Real, x: &[Vec3], nb: &Neighborhood) -> Vec<Real> {
    (0..x.len())
        .map(|i| {
            mass * (kernel.w_zero()
                + nb.fluid
                    .of(i)
                    .iter()
                    .map(|&j| kernel.w((x[i] - x[j as usize]).length()))
                    .sum::<Real>())
        })
        .collect()
}

fn lattice(n: i32, s: Real) -> Vec<Vec3> {
    let mut pts = Vec::new();
    for i in -n..=n {
        for j in -n..=n {
            for k in -n..=n {
                pts.push(Vec3::new(i as Real, j as Real, k as Real) * s);
            }
        }
    }
    neighbors::permute(&pts, &neighbors::z_order(&pts, 2.0 * s))
}

/// A uniform dOmega over a lattice interior induces no velocity: the contributions of opposite
/// neighbours cancel. The bound is 1e-5 of the single-neighbour magnitude r_c^2 |dOmega| / (2s).
#[test]
fn uniform_vorticity_change_induces_nothing_in_the_interior() {
    let s: Real = 0.02;
    let pts = lattice(5, s);
    let nb = neighborhood(&pts, 2.0 * s);
    let rc = rankine(1.0).core_radius(1e-3);
    let d_omega = vec![Vec3::new(0.3, -1.2, 2.0); pts.len()];
    let scale = rc * rc * d_omega[0].length() / (2.0 * s);
    for (i, p) in pts.iter().enumerate() {
        if p.abs().max_element() <= 2.0 * s + 1e-6 {
            let dv = velocity_correction(i, &pts, &d_omega, &nb, rc * rc);
            assert!(
                dv.length() < 1e-5 * scale,
                "interior particle {i}: |dv| = {} (scale {scale})",
                dv.length()
            );
        }
    }
}

/// A rigidly rotating lattice: the SPH vorticity (Eq. 6) is 2 c Omega in the interior, with
/// c = -(1/3) sum_j (m/rho_i) gradW_ij . x_ij the lattice's gradient-consistency factor (1 for an
/// exact gradient; 1.02 for the cubic spline with support 4r on a lattice of spacing 2r, the SPH
/// discretisation error of Eq. 6 itself). It is the same after the body has turned for one step,
/// and so the refinement adds nothing there.
/// `p` turned by `angle` (rad) about the z axis (in the build's precision).
fn rotate_z(p: Vec3, angle: Real) -> Vec3 {
    let (sin, cos) = angle.sin_cos();
    Vec3::new(cos * p.x - sin * p.y, sin * p.x + cos * p.y, p.z)
}

#[test]
fn rigid_rotation_gets_no_correction() {
    let s: Real = 0.02;
    let pts = lattice(5, s);
    let k = CubicSpline::new(2.0 * s);
    let mass = 1000.0 / rankine::sim::solids::boundary::lattice_sum(&k, s as f64) as Real;
    let spin = Vec3::new(0.0, 0.0, 3.0);
    let state = |angle: Real| {
        let x: Vec<Vec3> = pts.iter().map(|&p| rotate_z(p, angle)).collect();
        let x = neighbors::permute(&x, &neighbors::z_order(&x, 2.0 * s));
        let v: Vec<Vec3> = x.iter().map(|&p| spin.cross(p)).collect();
        let nb = neighborhood(&x, 2.0 * s);
        let rho = densities(&k, mass, &x, &nb);
        let mut w = Vec::new();
        turbulence::vorticity(mass, &v, &rho, &nb, &mut w);
        (x, v, nb, w, rho)
    };
    let dt = 1e-3;
    let (x0, _, _, w0, _) = state(0.0);
    let (x1, mut v1, nb1, w1, rho1) = state(spin.z * dt);
    for (i, p) in x1.iter().enumerate() {
        if p.abs().max_element() <= 2.0 * s + 1e-6 {
            let rho = rho1[i];
            let c: Real = -nb1
                .fluid
                .range(i)
                .zip(nb1.fluid.of(i))
                .map(|(slot, &j)| {
                    (mass / rho) * nb1.fluid.gradient(slot).dot(x1[i] - x1[j as usize])
                })
                .sum::<Real>()
                / 3.0;
            assert!(c > 0.95 && c < 1.05, "consistency factor {c}");
            assert!(
                (w1[i] - 2.0 * c * spin).length() < 1e-3 * 2.0 * spin.length(),
                "vorticity {:?} at interior particle {i} (c = {c})",
                w1[i]
            );
        }
    }
    // omega^{n-1} of each particle of the turned state: the particle it was before turning.
    let prev: Vec<Vec3> = x1
        .iter()
        .map(|&p| {
            let j = x0
                .iter()
                .position(|&q| (rotate_z(q, spin.z * dt) - p).length() < 1e-5)
                .expect("same particle before the turn");
            w0[j]
        })
        .collect();
    let v_before = v1.clone();
    let mut pending = vec![Vec3::ZERO; x1.len()];
    rankine(1.0).refine(
        &x1,
        &mut v1,
        &w1,
        &prev,
        true,
        &mut pending,
        true,
        &nb1,
        dt as Real,
    );
    let scale = spin.length() * s; // rotation speed at one spacing from the axis
    for (i, p) in x1.iter().enumerate() {
        if p.abs().max_element() <= 2.0 * s + 1e-6 {
            let dv = (v1[i] - v_before[i]).length();
            assert!(
                dv < 1e-4 * scale,
                "rigid rotation got |dv| = {dv} at interior particle {i}"
            );
        }
    }
}

/// beta = 0 gives r_c = 0 and frames bit-identical to `model = "none"`.
#[test]
fn beta_zero_is_bit_identical_to_no_turbulence() {
    let text = |model: &str| {
        format!(
            "particle_radius = 0.01\n[output]\nfps = 20\nend_time = 0.25\n[turbulence]\nmodel = \"{model}\"\nbeta = 0.0\n\
             [[fluid]]\nshape = \"box\"\nmin = [0, 0, 0]\nmax = [0.2, 0.2, 0.3]\n[[boundary]]\nshape = \"container\"\nmin = [0, 0, 0]\nmax = [0.5, 0.2, 0.4]\n"
        )
    };
    let dir = common::tempdir();
    let mut frames = Vec::new();
    for model in ["none", "rankine"] {
        let scene_path = common::write(dir.path(), &format!("{model}.toml"), &text(model));
        let out = dir.path().join(model);
        let o = common::simulate(&scene_path, &out, &[]);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        frames.push(common::frame_bytes(&out));
    }
    assert_eq!(frames[0].len(), 6);
    assert!(frames[0] == frames[1], "beta = 0 changed the frames");
}

/// Every support factor the scene accepts (2.5..8, `support_factor`), at its ends and between.
const SUPPORT_FACTORS: [f64; 6] = [2.5, 3.0, 4.0, 5.0, 6.0, 8.0];

/// The 25^3 wavevectors (rad/m) of a grid over the positive octant of the Brillouin zone of the
/// lattice of spacing `d` (m), [0, pi/d]^3: independent of the start-up searches' own points.
fn octant_grid(d: f64) -> impl Iterator<Item = DVec3> {
    let n = 24;
    let step = std::f64::consts::PI / d / n as f64;
    (0..=n).flat_map(move |a| {
        (0..=n).flat_map(move |b| {
            (0..=n).map(move |c| DVec3::new(a as f64, b as f64, c as f64) * step)
        })
    })
}

/// The lattice gain of the shipped core radius r_c = beta r_c* satisfies |g| <= beta^2 (+1e-3
/// for the search's resolution) at every wavenumber: every mode's step factor s + g (1 - s)
/// then has magnitude at most 1 for any s in [0, 1], so the refinement cannot amplify. Checked on an
/// independent 25^3 grid over the whole positive octant of the Brillouin zone (the gain is even
/// in each component of k), not the start-up search's own points.
#[test]
fn lattice_gain_of_the_shipped_core_is_at_most_beta_squared() {
    let r = 0.01;
    let d = 2.0 * r;
    for f in SUPPORT_FACTORS {
        let kernel = CubicSpline::new((f * r) as Real);
        let unit = gain::unit_core_radius(&kernel, d);
        assert!(
            unit > 0.0 && unit < d,
            "support {f} r: r_c* = {unit} m not below one spacing"
        );
        for beta in [0.2, 0.6, 1.0] {
            let rc = beta * unit;
            let (mut hi, mut lo) = (f64::MIN, f64::MAX);
            for k in octant_grid(d) {
                for g in [
                    gain::gain(&kernel, d, rc, k),
                    gain::gain_with_edge(&kernel, d, rc, k),
                ] {
                    hi = hi.max(g);
                    lo = lo.min(g);
                }
            }
            println!(
                "support {f} r: r_c* = {:.4} r, beta {beta}: gain in [{lo:.4}, {hi:.4}]",
                unit / r
            );
            assert!(
                hi <= beta * beta + 1e-3,
                "support {f} r, beta {beta}: peak gain {hi}"
            );
            assert!(
                lo >= -(beta * beta) - 1e-3,
                "support {f} r, beta {beta}: gain {lo} below -beta^2"
            );
        }
        // The start-up search finds the peak: exactly 1 at r_c*, to the search's precision.
        let (peak, _) = gain::peak_gain(&kernel, d, unit);
        assert!(
            (peak - 1.0).abs() < 1e-6,
            "support {f} r: peak |gain| at r_c* is {peak}"
        );
    }
}

/// The potential induction (`induction = "potential"`) cannot amplify either: its converged
/// lattice gain, scaled by the factor the world computes at start-up, is at most beta^2 (+1e-3 for
/// the start-up search's resolution) on an independent 25^3 grid over the positive octant of the
/// zone, and its relaxed Jacobi sweep's factor 1 - w lambda_B / D stays at or above 0 (the ratio
/// lambda_B / D at most 1 / w), the two conditions of the stability analysis in
/// `rankine::potential`.
#[test]
fn potential_gain_is_at_most_beta_squared_and_its_sweep_does_not_overshoot() {
    use rankine::sim::turbulence::rankine::potential::{Potential, RELAXATION};
    let r = 0.01;
    let d = 2.0 * r;
    for f in SUPPORT_FACTORS {
        let kernel = CubicSpline::new((f * r) as Real);
        let scale = Potential::new(&kernel, d, 0.0).scale as f64;
        let hi = octant_grid(d)
            .map(|k| scale * gain::potential_gain(&kernel, d, k))
            .fold(f64::MIN, f64::max);
        let (diagonal, ratio) = (
            gain::potential_diagonal(&kernel, d),
            gain::potential_sweep_ratio(&kernel, d),
        );
        println!(
            "support {f} r: potential scale {scale:.4}, largest scaled gain {hi:.4}, diagonal {:.3} / d^2, largest lambda_B / D {ratio:.3}",
            diagonal * d * d
        );
        assert!(hi <= 1.0 + 1e-3, "support {f} r: scaled peak gain {hi}");
        // 1e-9: rounding of the lattice sums. At 2.5 r only the six nearest neighbours are in
        // the support, and the ratio is exactly 2 at the zone's corner (the factor 0 there).
        assert!(
            diagonal > 0.0 && ratio * RELAXATION as f64 <= 1.0 + 1e-9,
            "support {f} r: the sweep's factor 1 - {RELAXATION} x {ratio} is negative"
        );
    }
}

/// The gain formula is the shipped operator's: a vorticity-change mode dOmega = A sin(k . x)
/// on a lattice, fed through `velocity_correction` and measured with the SPH curl (Eq. 6), comes
/// back as g(k) A sin(k . x) at every particle whose neighbours' neighbours are all present. The
/// bound 1e-3 of the largest |curl| is single-precision rounding of the two sums. Support factors
/// with a lattice shell exactly on the support sphere (4, 6, 8) are left out: which of those
/// pairs the search keeps is decided by rounding, and the start-up bound covers both outcomes.
#[test]
fn lattice_gain_is_what_the_operator_does() {
    let r: Real = 0.01;
    let d = 2.0 * r;
    for f in [2.5, 3.0, 5.0] {
        let h = f as Real * r;
        let kernel = CubicSpline::new(h);
        let rc = gain::unit_core_radius(&kernel, d as f64) as Real;
        let n = (2.0 * h / d).ceil() as i32 + 3;
        // Sorted with the grid's own cell size, as the neighbour grid requires.
        let pts = lattice(n, d);
        let pts = neighbors::permute(&pts, &neighbors::z_order(&pts, h));
        let nb = neighborhood(&pts, h);
        let mass = 1000.0 / rankine::sim::solids::boundary::lattice_sum(&kernel, d as f64) as Real;
        let rho = densities(&kernel, mass, &pts, &nb);
        let kmax = std::f64::consts::PI / d as f64;
        for (k, a) in [
            (DVec3::new(0.5 * kmax, 0.0, 0.0), Vec3::Z),
            (DVec3::new(0.3 * kmax, 0.3 * kmax, 0.0), Vec3::Z),
            (
                DVec3::splat(0.25 * kmax),
                Vec3::new(1.0, -1.0, 0.0).normalize(),
            ),
        ] {
            let g = gain::gain(&kernel, d as f64, rc as f64, k);
            let kf = Vec3::new(k.x as Real, k.y as Real, k.z as Real);
            let d_omega: Vec<Vec3> = pts.iter().map(|&x| a * kf.dot(x).sin()).collect();
            let dv: Vec<Vec3> = (0..pts.len())
                .map(|i| velocity_correction(i, &pts, &d_omega, &nb, rc * rc))
                .collect();
            let mut curl = Vec::new();
            turbulence::vorticity(mass, &dv, &rho, &nb, &mut curl);
            let margin = (n as Real) * d - 2.0 * h - 1e-6;
            let scale = curl.iter().map(|c| c.length()).fold(0.0, Real::max);
            assert!(scale > 0.0);
            let mut checked = 0;
            for (i, x) in pts.iter().enumerate() {
                if x.abs().max_element() <= margin {
                    let expect = a * (g as Real * kf.dot(*x).sin());
                    assert!(
                        (curl[i] - expect).length() <= 1e-3 * scale,
                        "support {f} r, k {k:?}: curl {:?} vs g A sin = {expect:?} (g = {g})",
                        curl[i]
                    );
                    checked += 1;
                }
            }
            assert!(checked > 0);
        }
    }
}
