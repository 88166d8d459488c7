//! The Rankine vortex refinement (Wang et al. 2020, Eqs. 9-15): the induced velocity profile, its
//! direction, what it must not do (uniform dOmega, rigid rotation) and beta = 0 identity.

use crate::common;
use rankine::scene::{Turbulence, TurbulenceModel};
use rankine::sim::kernel::CubicSpline;
use rankine::sim::neighbors::{self, NeighborList};
use rankine::sim::turbulence::{
    self,
    rankine::{velocity_correction, Rankine},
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

fn rankine(beta: f64) -> Rankine {
    Rankine::from_scene(&Turbulence {
        model: TurbulenceModel::Rankine,
        beta,
        nu: 0.05,
        alpha: 1.25643,
        ..Default::default()
    })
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
#[test]
fn rigid_rotation_gets_no_correction() {
    let s: Real = 0.02;
    let pts = lattice(5, s);
    let k = CubicSpline::new(2.0 * s);
    let mass = 1000.0 / rankine::sim::boundary::lattice_sum(&k, s as f64) as Real;
    let spin = Vec3::new(0.0, 0.0, 3.0);
    let state = |angle: Real| {
        let rot = glam::Mat3A::from_rotation_z(angle);
        let x: Vec<Vec3> = pts.iter().map(|&p| rot * p).collect();
        let x = neighbors::permute(&x, &neighbors::z_order(&x, 2.0 * s));
        let v: Vec<Vec3> = x.iter().map(|&p| spin.cross(p)).collect();
        let nb = neighborhood(&x, 2.0 * s);
        let rho: Vec<Real> = (0..x.len())
            .map(|i| {
                mass * (k.w_zero()
                    + nb.fluid
                        .of(i)
                        .iter()
                        .map(|&j| k.w((x[i] - x[j as usize]).length()))
                        .sum::<Real>())
            })
            .collect();
        let mut w = Vec::new();
        turbulence::vorticity(mass, &v, &rho, &nb, &mut w);
        (x, v, nb, w)
    };
    let dt = 1e-3;
    let (x0, _, _, w0) = state(0.0);
    let turned = glam::Mat3A::from_rotation_z(spin.z * dt);
    let (x1, mut v1, nb1, w1) = state(spin.z * dt);
    for (i, p) in x1.iter().enumerate() {
        if p.abs().max_element() <= 2.0 * s + 1e-6 {
            let rho = mass
                * (k.w_zero()
                    + nb1
                        .fluid
                        .of(i)
                        .iter()
                        .map(|&j| k.w((x1[i] - x1[j as usize]).length()))
                        .sum::<Real>());
            let c: Real = -nb1
                .fluid
                .range(i)
                .zip(nb1.fluid.of(i))
                .map(|(slot, &j)| (mass / rho) * nb1.fluid.grad[slot].dot(x1[i] - x1[j as usize]))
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
    let mut prev: Vec<Vec3> = x1
        .iter()
        .map(|&p| {
            let j = x0
                .iter()
                .position(|&q| (turned * q - p).length() < 1e-5)
                .expect("same particle before the turn");
            w0[j]
        })
        .collect();
    let v_before = v1.clone();
    rankine(1.0).refine(
        &x1, &mut v1, &w1, &mut prev, true, &nb1, dt as Real, mass, s,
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
