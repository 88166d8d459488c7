//! Neighbour-search benchmark: the parts of the simulation's neighbour stage, timed one by one on
//! a real particle arrangement, in process.
//!
//!   cargo bench --bench neighbors [-- --rounds N --threads T --end-time S]
//!
//! Input: the reference dam break (`scenes/dam_break.toml`, 22,500 fluid particles, Rankine
//! refinement at beta 0.6) simulated in process to `--end-time` (default 0.4 s: the front is
//! running along the floor, so the arrangement is a mix of bulk, surface and splash). On that
//! state each part is repeated `--rounds` times (default 30) and the median is printed:
//! - `z_order`: the Morton keys and the sort;
//! - `grid`: the compact cell grid;
//! - `fluid list`: fluid-fluid pairs with kernel gradients, the density sum and the curl sum;
//! - `fluid list, no curl`: the same without the curl sum (scenes without the refinement);
//! - `boundary list`: fluid-boundary pairs with the boundary's Psi-weighted density sum.
//!
//! ns/pair is the part's time over the fluid-fluid pairs (for the boundary list, over its own
//! pairs). Rows are appended to target/bench/neighbors.csv.

#[path = "common/child.rs"]
mod child;

use child::{append_csv, flag, median};
use rankine::primitives::neighbors::{self, Grid};
use rankine::scene;
use rankine::World;
use std::io::Write;
use std::path::Path;
use std::time::Instant;

/// Median wall time (s) of `rounds` calls of `f`.
fn time(rounds: usize, mut f: impl FnMut()) -> f64 {
    median(
        (0..rounds)
            .map(|_| {
                let t = Instant::now();
                f();
                t.elapsed().as_secs_f64()
            })
            .collect(),
    )
}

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
    let fluid_list =
        |velocities| neighbors::build(&kernel, &x, &grid, &x, &grid, true, None, velocities);
    let boundary_list = || {
        neighbors::build(
            &kernel,
            &x,
            &grid,
            &bnd.x,
            &bnd.grid,
            false,
            Some(&bnd.psi),
            None,
        )
    };
    let fluid_pairs = fluid_list(None).0.pairs();
    let boundary_pairs = boundary_list().0.pairs();

    let parts: Vec<(&str, f64, usize)> = vec![
        (
            "z_order",
            time(rounds, || {
                std::hint::black_box(neighbors::z_order(&x, h));
            }),
            fluid_pairs,
        ),
        (
            "grid",
            time(rounds, || {
                std::hint::black_box(Grid::build(&x, h));
            }),
            fluid_pairs,
        ),
        (
            "fluid list",
            time(rounds, || {
                std::hint::black_box(fluid_list(Some(&v)));
            }),
            fluid_pairs,
        ),
        (
            "fluid list, no curl",
            time(rounds, || {
                std::hint::black_box(fluid_list(None));
            }),
            fluid_pairs,
        ),
        (
            "boundary list",
            time(rounds, || {
                std::hint::black_box(boundary_list());
            }),
            boundary_pairs,
        ),
    ];

    println!(
        "reference dam break at t = {end} s: {} fluid particles, {fluid_pairs} fluid pairs ({:.1} per particle), {boundary_pairs} boundary pairs; {threads} threads, median of {rounds}",
        x.len(),
        fluid_pairs as f64 / x.len() as f64
    );
    println!("| part | ms | ns / pair |");
    println!("|---|---|---|");
    let mut csv = append_csv(
        &root.join("target/bench/neighbors.csv"),
        "part,threads,particles,pairs,seconds,ns_per_pair",
    );
    for (name, s, pairs) in parts {
        let ns = s * 1e9 / pairs as f64;
        println!("| {name} | {:.2} | {ns:.2} |", s * 1e3);
        writeln!(csv, "{name},{threads},{},{pairs},{s:.6},{ns:.3}", x.len()).unwrap();
    }
}
