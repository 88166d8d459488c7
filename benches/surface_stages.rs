//! Surface-stage benchmark in process: the stages of one reconstruction (kernels, field,
//! contour, attributes and cleanup), timed on a real frame without process start-up or file
//! input and output, so that a change to one stage can be measured against the noise of a
//! shared machine.
//!
//!   cargo bench --bench surface_stages [-- --rounds N --threads T]
//!
//! Input: frame 15 (t = 0.6 s) of the reference dam break, 22,500 particles at r = 0.01 m, as
//! `cargo bench --bench surface` writes it (target/bench/surface/dam_15.ply; run that bench once
//! first). Parameters as that bench: smoothing length 2 r, cube size 0.5 r; isotropic at iso 0.6
//! and anisotropic at its calibrated iso, with velocity and vorticity carried to the vertices
//! (the default). Each reconstruction is repeated `--rounds` times (default 15) and the median of
//! every stage is printed. Rows are appended to target/bench/surface_stages.csv.

#[path = "common/child.rs"]
mod child;

use child::{append_csv, flag, median};
use rankine::io::ply;
use rankine::surface::{self, SurfaceParams};
use std::io::Write;
use std::path::Path;

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let rounds: usize = flag(&args, "--rounds").map_or(15, |v| v.parse().expect("--rounds N"));
    let threads: usize = flag(&args, "--threads").map_or(2, |v| v.parse().expect("--threads T"));
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build_global()
        .expect("thread pool");
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let input = root.join("target/bench/surface/dam_15.ply");
    let file = std::fs::File::open(&input).unwrap_or_else(|e| {
        panic!(
            "{}: {e}; run `cargo bench --bench surface` once to write it",
            input.display()
        )
    });
    let cloud = ply::read_particles(std::io::BufReader::new(file)).expect("a particle PLY");
    let positions: Vec<[f32; 3]> = cloud
        .particles
        .iter()
        .map(|p| [p.0[0], p.0[1], p.0[2]])
        .collect();
    let fields = rankine::meshing::particle_fields(&cloud).expect("the frame has velocities");
    println!(
        "dam-break frame 15: {} particles; {threads} threads, median of {rounds}",
        positions.len()
    );
    println!("| kernel | kernels ms | field ms | contour ms | attributes and cleanup ms | total ms | triangles |");
    println!("|---|---|---|---|---|---|---|");
    let mut csv = append_csv(
        &root.join("target/bench/surface_stages.csv"),
        "kernel,threads,rounds,kernels_ms,field_ms,contour_ms,post_ms,total_ms,triangles",
    );
    for (label, anisotropic, iso) in [("isotropic", false, Some(0.6)), ("anisotropic", true, None)]
    {
        let params = SurfaceParams {
            particle_radius: 0.01,
            anisotropic,
            iso,
            ..Default::default()
        };
        let mut stages: [Vec<f64>; 5] = Default::default();
        let mut triangles = 0;
        for _ in 0..rounds {
            let t = std::time::Instant::now();
            let (mesh, s) = surface::reconstruct_within(&positions, Some(&fields), &params, None)
                .expect("no memory limit");
            let total = t.elapsed();
            triangles = mesh.triangles.len();
            for (v, d) in stages
                .iter_mut()
                .zip([s.kernels, s.field, s.contour, s.post, total])
            {
                v.push(d.as_secs_f64() * 1e3);
            }
        }
        let m = stages.map(median);
        println!(
            "| {label} | {:.1} | {:.1} | {:.1} | {:.1} | {:.1} | {triangles} |",
            m[0], m[1], m[2], m[3], m[4]
        );
        writeln!(
            csv,
            "{label},{threads},{rounds},{:.2},{:.2},{:.2},{:.2},{:.2},{triangles}",
            m[0], m[1], m[2], m[3], m[4]
        )
        .unwrap();
    }
}
