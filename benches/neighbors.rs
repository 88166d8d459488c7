//! Neighbour-search benchmark: the parts of the simulation's neighbour stage, timed one by one on
//! a real particle arrangement, in process.
//!
//!   cargo bench --bench neighbors [-- --rounds N --threads T --end-time S]
//!
//! Input: the reference dam break (`scenes/dam_break.toml`, 22,500 fluid particles, Rankine
//! refinement at beta 0.6) simulated in process to `--end-time` (default 0.4 s: the front is
//! running along the floor, so the arrangement is a mix of bulk, surface and splash). On that
//! state each part is repeated `--rounds` times (default 30), the parts taking turns within
//! every round, and the median and the fastest round are printed:
//! - `z_order`: the Morton keys and the sort;
//! - `grid`: the compact cell grid;
//! - `fluid list`: fluid-fluid pairs with kernel gradients, the density sum and the curl sum;
//! - `fluid list, no curl`: the same without the curl sum (scenes without the refinement);
//! - `fluid list + potential sums`: the fluid list with the potential induction's pair sums of
//!   a give-back step (`turbulence.induction = "potential"`,
//!   [`rankine::sim::turbulence::rankine::potential`]: the sweep, the curl of psi and the
//!   kept-back Laplacian);
//! - `fluid list + potential sweep`: the same with the sums of a step between give-backs (the
//!   sweep and the kept-back Laplacian, not the curl; `turbulence.interval` > 1);
//! - `boundary list`: fluid-boundary pairs with the boundary's Psi-weighted density sum.
//!
//! Each list is rebuilt into the allocations of its own last list, and every part runs on a
//! worker of the thread pool, as in the simulation.
//! ns/pair is the part's median time over the fluid-fluid pairs (for the boundary list, over its
//! own pairs). Rows (the medians) are appended to target/bench/neighbors.csv.

#[path = "common/child.rs"]
mod child;

use child::{append_csv, flag, median};
use rankine::primitives::neighbors::{self, Grid};
use rankine::scene;
use rankine::sim::turbulence::rankine::potential::Potential;
use rankine::World;
use std::io::Write;
use std::path::Path;
use std::time::Instant;

/// One timed part of the stage.
type Part<'a> = Box<dyn FnMut() + Send + 'a>;

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let rounds: usize = flag(&args, "--rounds").map_or(30, |v| v.parse().expect("--rounds N"));
    let threads: usize = flag(&args, "--threads").map_or(2, |v| v.parse().expect("--threads T"));
    let end: f64 = flag(&args, "--end-time").map_or(0.4, |v| v.parse().expect("--end-time S"));
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build_global()
        .expect("thread pool");
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let path = root.join("scenes/dam_break.toml");
    let scn = scene::load(&path).expect("the reference scene loads");
    let mut world = World::new(&scn).expect("the reference scene builds");
    while world.time() < end - 1e-9 {
        world
            .step(end - world.time())
            .expect("the reference scene is stable");
    }
    let kernel = world.params.kernel;
    let h = kernel.support();
    let fields = world.frame_fields().expect("fields");
    let (x, v) = (fields.x.to_vec(), fields.v.to_vec());
    let perm = neighbors::z_order(&x, h);
    let x: Vec<_> = neighbors::permute(&x, &perm);
    let v: Vec<_> = neighbors::permute(&v, &perm);
    let grid = Grid::build(&x, h);
    let bnd = &world.boundary;
    // The potential induction's pair sums (`induction = "potential"`) on the same pairs, with
    // the state's velocity standing in for psi and the refined vorticity (only the time is read).
    let potential = Potential::new(&kernel, 2.0 * scn.particle_radius, 1.0e-6);
    let half: Vec<_> = v.iter().map(|&v| v * 0.5).collect();
    let sums = [
        potential.fluid_pairs(&v, Some(&v), &half),
        potential.fluid_pairs(&v, None, &half),
    ];
    // Each list part is rebuilt into the allocations of its own last list, as the simulation's
    // neighbour stage does ([`neighbors::rebuild`]).
    let list_part = |curl: bool, potential: Option<usize>| {
        let (x, v, grid, kernel) = (&x, &v, &grid, &kernel);
        let fluid_sums = potential.map(|k| &sums[k]);
        let mut stale = neighbors::NeighborList::default();
        move || {
            let stale_list = std::mem::take(&mut stale);
            let velocities = curl.then_some(v.as_slice());
            // Every output goes through `black_box`, so that none of the sums is left out.
            stale = if fluid_sums.is_some() {
                let out = neighbors::rebuild(
                    stale_list, kernel, x, grid, x, grid, true, None, velocities, false, fluid_sums,
                );
                std::hint::black_box(out).0
            } else {
                let sums = None::<&neighbors::NoPairSum>;
                let out = neighbors::rebuild(
                    stale_list, kernel, x, grid, x, grid, true, None, velocities, false, sums,
                );
                std::hint::black_box(out).0
            };
        }
    };
    let boundary_part = {
        let (x, grid, kernel) = (&x, &grid, &kernel);
        let mut stale = neighbors::NeighborList::default();
        move || {
            let out = neighbors::rebuild(
                std::mem::take(&mut stale),
                kernel,
                x,
                grid,
                &bnd.x,
                &bnd.grid,
                false,
                Some(&bnd.psi),
                None,
                false,
                None::<&neighbors::NoPairSum>,
            );
            stale = std::hint::black_box(out).0;
        }
    };
    let fluid_pairs = neighbors::build(&kernel, &x, &grid, &x, &grid, true, None, None)
        .0
        .pairs();
    let boundary_pairs = neighbors::build(
        &kernel,
        &x,
        &grid,
        &bnd.x,
        &bnd.grid,
        false,
        Some(&bnd.psi),
        None,
    )
    .0
    .pairs();

    let mut parts: Vec<(&str, Part<'_>, usize)> = vec![
        (
            "z_order",
            Box::new(|| {
                std::hint::black_box(neighbors::z_order(&x, h));
            }),
            fluid_pairs,
        ),
        (
            "grid",
            Box::new(|| {
                std::hint::black_box(Grid::build(&x, h));
            }),
            fluid_pairs,
        ),
        ("fluid list", Box::new(list_part(true, None)), fluid_pairs),
        (
            "fluid list, no curl",
            Box::new(list_part(false, None)),
            fluid_pairs,
        ),
        (
            "fluid list + potential sums",
            Box::new(list_part(true, Some(0))),
            fluid_pairs,
        ),
        (
            "fluid list + potential sweep",
            Box::new(list_part(true, Some(1))),
            fluid_pairs,
        ),
        ("boundary list", Box::new(boundary_part), boundary_pairs),
    ];
    // The parts alternate within every round, so that the host's drift reaches all of them alike.
    // They run on a worker of the pool, as the simulation's steps do (`World::step`): from the
    // main thread every parallel loop would wake a worker and sleep until it is done.
    let mut seconds = vec![Vec::with_capacity(rounds); parts.len()];
    rayon::scope(|_| {
        // One untimed call each first: the lists' allocations come from the first build.
        for (_, part, _) in parts.iter_mut() {
            part();
        }
        for _ in 0..rounds {
            for ((_, part, _), times) in parts.iter_mut().zip(&mut seconds) {
                let t = Instant::now();
                part();
                times.push(t.elapsed().as_secs_f64());
            }
        }
    });
    let parts: Vec<(&str, f64, f64, usize)> = parts
        .into_iter()
        .zip(seconds)
        .map(|((name, _, pairs), times)| {
            let fastest = times.iter().copied().fold(f64::INFINITY, f64::min);
            (name, median(times), fastest, pairs)
        })
        .collect();

    println!(
        "reference dam break at t = {end} s: {} fluid particles, {fluid_pairs} fluid pairs ({:.1} per particle), {boundary_pairs} boundary pairs; {threads} threads, median of {rounds}",
        x.len(),
        fluid_pairs as f64 / x.len() as f64
    );
    println!("| part | ms | ns / pair | fastest round, ms |");
    println!("|---|---|---|---|");
    let mut csv = append_csv(
        &root.join("target/bench/neighbors.csv"),
        "part,threads,particles,pairs,seconds,ns_per_pair",
    );
    for (name, s, fastest, pairs) in parts {
        let ns = s * 1e9 / pairs as f64;
        println!(
            "| {name} | {:.2} | {ns:.2} | {:.2} |",
            s * 1e3,
            fastest * 1e3
        );
        // Quoted: a part's name may hold a comma.
        writeln!(
            csv,
            "\"{name}\",{threads},{},{pairs},{s:.6},{ns:.3}",
            x.len()
        )
        .unwrap();
    }
}
