//! Neighbour search: identical to brute force.

use rankine::primitives::kernel::CubicSpline;
use rankine::primitives::neighbors::{self, Grid};
use rankine::{Real, Vec3};
use std::collections::BTreeSet;

/// Points with clustered, uneven density (a splash-like mix), deterministic.
fn random_points(n: usize, seed: u64) -> Vec<Vec3> {
    let mut s = seed;
    let mut next = move || {
        s ^= s << 13;
        s ^= s >> 7;
        s ^= s << 17;
        (s >> 11) as f64 / (1u64 << 53) as f64
    };
    (0..n)
        .map(|i| {
            let spread = if i % 3 == 0 { 0.05 } else { 0.4 };
            Vec3::new(
                (next() * spread) as Real,
                (next() * spread - 0.2) as Real,
                (next() * 0.3) as Real,
            )
        })
        .collect()
}

fn brute(points: &[Vec3], targets: &[Vec3], h: Real, same: bool) -> Vec<BTreeSet<usize>> {
    points
        .iter()
        .enumerate()
        .map(|(i, &p)| {
            targets
                .iter()
                .enumerate()
                .filter(|&(j, &q)| !(same && i == j) && (p - q).length_squared() < h * h)
                .map(|(j, _)| j)
                .collect()
        })
        .collect()
}

/// Our lists, mapped back to the original (unsorted) indices. The query set goes the way of the
/// simulation (keys from the sort, the grid from them, the list rebuilt into a stale one, with
/// kernel values); the target set the way of the other callers.
fn ours(k: &CubicSpline, points: &[Vec3], targets: &[Vec3], same: bool) -> Vec<BTreeSet<usize>> {
    let h = k.support();
    let (pp, keys) = neighbors::z_order_keyed(points, h);
    // The permutation of an unstable sort of (key, index) pairs, the unique z-order.
    let mut reference: Vec<(u64, u32)> = points
        .iter()
        .enumerate()
        .map(|(i, &x)| (neighbors::morton(neighbors::cell_of(x, 1.0 / h)), i as u32))
        .collect();
    reference.sort_unstable();
    assert!(
        pp.iter().zip(&reference).all(|(&p, &(_, i))| p == i),
        "the stable sort is the unique z-order"
    );
    let tp = if same {
        pp.clone()
    } else {
        neighbors::z_order(targets, h)
    };
    let ps = neighbors::permute(points, &pp);
    let ts = neighbors::permute(targets, &tp);
    for (x, &key) in ps.iter().zip(&keys) {
        assert_eq!(
            key,
            neighbors::morton(neighbors::cell_of(*x, 1.0 / h)),
            "sorted key"
        );
    }
    let pg = Grid::from_sorted_keys(&ps, &keys, h);
    let tg = Grid::build(&ts, h);
    // A stale list of another size (the first half of the queries) to rebuild into.
    let half = &ps[..ps.len() / 2];
    let (stale, _, _) =
        neighbors::build(k, half, &Grid::build(half, h), &ts, &tg, false, None, None);
    let (list, sums, _, _) = neighbors::rebuild(
        stale,
        k,
        &ps,
        &pg,
        &ts,
        &tg,
        same,
        None,
        None,
        true,
        None::<&neighbors::NoPairSum>,
    );
    let mut out = vec![BTreeSet::new(); points.len()];
    for i in 0..ps.len() {
        assert!(
            list.of(i).windows(2).all(|p| p[0] < p[1]),
            "neighbours of {i} strictly ascending (no duplicates)"
        );
        let mut w = 0.0;
        for (slot, &j) in list.range(i).zip(list.of(i)) {
            let d = ps[i] - ts[j as usize];
            assert_eq!(
                list.gradient(slot),
                k.w_and_grad(d, d.length()).1,
                "stored gradient of pair ({i}, {j})"
            );
            assert_eq!(
                list.w[slot].to_bits(),
                k.w(d.length()).to_bits(),
                "stored kernel value of pair ({i}, {j})"
            );
            w += k.w(d.length());
        }
        assert!(
            (w - sums[i]).abs() <= 1e-4 * w.max(1.0),
            "kernel sum of particle {i}"
        );
        out[pp[i] as usize] = list
            .of(i)
            .iter()
            .map(|&j| tp[j as usize] as usize)
            .collect();
    }
    out
}

#[test]
fn fluid_fluid_lists_equal_brute_force_on_random_points() {
    let k = CubicSpline::new(0.04);
    let pts = random_points(3000, 0x9e3779b97f4a7c15);
    assert_eq!(ours(&k, &pts, &pts, true), brute(&pts, &pts, 0.04, true));
}

#[test]
fn fluid_boundary_lists_equal_brute_force() {
    let k = CubicSpline::new(0.03);
    let fluid = random_points(2000, 7);
    let solid = random_points(1500, 11);
    assert_eq!(
        ours(&k, &fluid, &solid, false),
        brute(&fluid, &solid, 0.03, false)
    );
}

/// The grid's two cell indexes give the same lists: a compact block is looked up densely; the
/// same block with a few points 50 m away (a box of 10^7 cells for about 600 occupied ones) falls
/// back to the hash map. Both match brute force, and the block's lists are the same in both.
#[test]
fn dense_and_hashed_cell_indexes_find_the_same_neighbours() {
    let k = CubicSpline::new(0.04);
    let block = random_points(2000, 3);
    let mut spread = block.clone();
    spread.extend((0..30).map(|i| Vec3::new(50.0, 0.01 * i as Real, 50.0)));
    for (pts, dense) in [(&block, true), (&spread, false)] {
        let order = neighbors::z_order(pts, 0.04);
        let sorted = neighbors::permute(pts, &order);
        assert_eq!(Grid::build(&sorted, 0.04).dense(), dense);
    }
    let compact = ours(&k, &block, &block, true);
    let sparse = ours(&k, &spread, &spread, true);
    assert_eq!(compact, brute(&block, &block, 0.04, true));
    assert_eq!(sparse, brute(&spread, &spread, 0.04, true));
    assert_eq!(&sparse[..block.len()], &compact[..]);
}

/// On an already z-sorted set the sort is the identity, and the lists still match brute force.
#[test]
fn z_sorted_set_is_stable_and_exact() {
    let k = CubicSpline::new(0.04);
    let pts = random_points(2500, 3);
    let sorted = neighbors::permute(&pts, &neighbors::z_order(&pts, 0.04));
    let again = neighbors::z_order(&sorted, 0.04);
    assert!(
        again.iter().enumerate().all(|(i, &p)| p as usize == i),
        "re-sorting a sorted set moved particles"
    );
    assert_eq!(
        ours(&k, &sorted, &sorted, true),
        brute(&sorted, &sorted, 0.04, true)
    );
}

/// Neighbours of a regular lattice: 26 within a support of two spacings (strict inequality
/// excludes the 6 lattice points at exactly h).
#[test]
fn lattice_interior_has_26_neighbours() {
    let s: Real = 0.02;
    let mut pts = Vec::new();
    for i in 0..9 {
        for j in 0..9 {
            for l in 0..9 {
                pts.push(Vec3::new(i as Real * s, j as Real * s, l as Real * s));
            }
        }
    }
    // Just below two spacings, so that rounding cannot decide about the points at exactly 2s.
    let h = 2.0 * s * 0.9999;
    let k = CubicSpline::new(h);
    let b = brute(&pts, &pts, h, true);
    assert_eq!(b[4 * 81 + 4 * 9 + 4].len(), 26);
    assert_eq!(ours(&k, &pts, &pts, true), b);
}

/// XSPH smooths with the kernel values the list stores: the same bits as the per-pair kernel
/// evaluated from the positions, summed in the same order.
#[test]
fn stored_kernel_values_serve_xsph_as_the_per_pair_kernel() {
    use rankine::sim::{viscosity, Neighborhood};
    let k = CubicSpline::new(0.04);
    let pts = random_points(2000, 5);
    let (perm, keys) = neighbors::z_order_keyed(&pts, 0.04);
    let x = neighbors::permute(&pts, &perm);
    let grid = Grid::from_sorted_keys(&x, &keys, 0.04);
    let (fluid, _, _, _) = neighbors::rebuild(
        Default::default(),
        &k,
        &x,
        &grid,
        &x,
        &grid,
        true,
        None,
        None,
        true,
        None::<&neighbors::NoPairSum>,
    );
    let nb = Neighborhood {
        boundary: neighbors::NeighborList {
            offsets: vec![0; x.len() + 1],
            ..Default::default()
        },
        fluid,
    };
    let v: Vec<Vec3> = x.iter().map(|p| Vec3::new(p.y, -p.x, 0.3 * p.z)).collect();
    let rho: Vec<Real> = (0..x.len()).map(|i| 990.0 + (i % 17) as Real).collect();
    let (eps, mass) = (0.05, 0.008);
    let smoothed = viscosity::xsph(eps, mass, &v, &rho, &nb);
    for i in 0..x.len() {
        let mut sum = Vec3::ZERO;
        for &j in nb.fluid.of(i) {
            let j = j as usize;
            sum += (v[j] - v[i]) * ((mass / rho[j]) * k.w((x[i] - x[j]).length()));
        }
        let expected = v[i] + sum * eps;
        for c in 0..3 {
            assert_eq!(
                smoothed[i][c].to_bits(),
                expected[c].to_bits(),
                "particle {i}"
            );
        }
    }
}

/// A pair sum that rides in pass 2 ([`neighbors::rebuild`]) sees every pair of the list it
/// builds once, with that pair's offset, squared distance, gradient factor and stored gradient:
/// the potential induction's sums are taken there instead of in a pass of their own.
#[test]
fn a_pair_sum_in_pass_2_sees_every_pair_of_the_list_once() {
    /// Per point: the number of pairs, sum_j j, sum_j |x_ij|^2, sum_j f r^2 - x_ij . g (zero
    /// when g = f x_ij) and sum_j g.
    struct Probe;
    impl neighbors::PairSum for Probe {
        type Sum = (u32, u64, f64, f64, Vec3);
        fn add(
            &self,
            s: &mut Self::Sum,
            _: usize,
            j: usize,
            d: Vec3,
            r2: Real,
            f: Real,
            g: Vec3,
            c: Real,
        ) {
            assert_eq!(c, 0.0, "no Laplacian weights asked for");
            s.0 += 1;
            s.1 += j as u64;
            s.2 += r2 as f64;
            s.3 += (f * r2 - d.dot(g)) as f64;
            s.4 += g;
        }
    }
    let k = CubicSpline::new(0.04);
    let h = k.support();
    for same in [true, false] {
        let points = neighbors::permute(
            &random_points(3000, 7),
            &neighbors::z_order(&random_points(3000, 7), h),
        );
        let targets = if same {
            points.clone()
        } else {
            let t = random_points(2000, 11);
            neighbors::permute(&t, &neighbors::z_order(&t, h))
        };
        let (pg, tg) = (Grid::build(&points, h), Grid::build(&targets, h));
        let (list, _, _, sums) = neighbors::rebuild(
            Default::default(),
            &k,
            &points,
            &pg,
            &targets,
            &tg,
            same,
            None,
            None,
            false,
            Some(&Probe),
        );
        assert_eq!(sums.len(), points.len());
        for (i, s) in sums.iter().enumerate() {
            let mut expect = (0u32, 0u64, 0.0f64, Vec3::ZERO);
            for (j, g) in list.pairs_of(i) {
                let d = points[i] - targets[j];
                expect.0 += 1;
                expect.1 += j as u64;
                expect.2 += d.length_squared() as f64;
                expect.3 += g;
            }
            assert_eq!((s.0, s.1), (expect.0, expect.1), "pairs of point {i}");
            assert!(
                (s.2 - expect.2).abs() <= 1e-5 * expect.2.max(1e-12),
                "sum of r^2 of point {i}: {} against {}",
                s.2,
                expect.2
            );
            // f r^2 and x_ij . g agree to rounding: |g| r is the scale of each term.
            let scale: f64 = list.pairs_of(i).map(|(_, g)| (g.length() * h) as f64).sum();
            assert!(
                s.3.abs() <= 1e-5 * scale.max(1e-12),
                "x_ij . g = f r^2 for point {i}"
            );
            assert!(
                (s.4 - expect.3).length() <= 1e-5 * (scale / h as f64) as Real,
                "sum of gradients of point {i}"
            );
        }
    }
}

/// A pair sum that asks for Laplacian weights ([`neighbors::PairSum::laplacian_eta2`]) gets,
/// for every pair, c = -2 f r^2 / (r^2 + eta^2) to the bit, the scalar division it replaces
/// (the potential induction's frames depend on it), including runs of fewer than eight pairs,
/// where the pass takes its scalar path, and coincident points, where c is zero.
#[test]
fn laplacian_weights_in_pass_2_are_the_scalar_division_to_the_bit() {
    /// Per point: pairs whose c differs from the scalar form in any bit, pairs seen, and
    /// coincident pairs (r = 0) seen.
    struct Weights(Real);
    impl neighbors::PairSum for Weights {
        type Sum = (u32, u32, u32);
        fn add(
            &self,
            s: &mut Self::Sum,
            _: usize,
            _: usize,
            _: Vec3,
            r2: Real,
            f: Real,
            _: Vec3,
            c: Real,
        ) {
            let expect = if r2 > 1.0e-18 {
                -2.0 * f * r2 / (r2 + self.0)
            } else {
                0.0
            };
            s.0 += u32::from(c.to_bits() != expect.to_bits());
            s.1 += 1;
            s.2 += u32::from(r2 == 0.0);
        }
        fn laplacian_eta2(&self) -> Option<Real> {
            Some(self.0)
        }
    }
    let k = CubicSpline::new(0.04);
    let h = k.support();
    // A dense cloud (most points with more than eight pairs), a sparse one (fewer) and a point
    // that coincides with another.
    for (count, seed) in [(3000, 7), (150, 3)] {
        let mut raw = random_points(count, seed);
        raw.push(raw[0]);
        let points = neighbors::permute(&raw, &neighbors::z_order(&raw, h));
        let grid = Grid::build(&points, h);
        let (list, _, _, sums) = neighbors::rebuild(
            Default::default(),
            &k,
            &points,
            &grid,
            &points,
            &grid,
            true,
            None,
            None,
            false,
            Some(&Weights(0.01 * h * h)),
        );
        let pairs: u32 = sums.iter().map(|s| s.1).sum();
        assert_eq!(pairs as usize, list.pairs(), "every pair seen once");
        // Both paths of the pass (runs of eight pairs or more in vector code, shorter ones in
        // scalar code; on a processor without AVX2 the first is the four-wide form) and the
        // coincident pair, in each cloud.
        let long = sums.iter().filter(|s| s.1 >= 8).count();
        let short = sums.iter().filter(|s| (1..8).contains(&s.1)).count();
        let coincident: u32 = sums.iter().map(|s| s.2).sum();
        assert!(
            long > 0 && short > 0 && coincident == 2,
            "{long} points with 8 pairs or more, {short} with 1 to 7, {coincident} coincident pairs"
        );
        let wrong: u32 = sums.iter().map(|s| s.0).sum();
        assert_eq!(
            wrong, 0,
            "{wrong} of {pairs} weights differ from the scalar division"
        );
    }
}
