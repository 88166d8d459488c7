//! Dam break front (scenes/martin_moyce.toml): the front position Z = x_front / a against
//! T = t sqrt(2 g / a) stays within 15 % of the measured data for T <= 3 (the bound,
//! physics.md "Validation data": +-10-15 % in Z is the usual agreement of SPH codes).
//!
//! "The measured data" are two experiments, Martin & Moyce 1952 (a = 2.25 in) and Koshizuka &
//! Oka 1996; they differ from each other by up to 7 % at T ~ 1.2 (gate removal affects the early
//! front differently in each), so the error at each time is taken against the nearer of the two.
//! Both errors are printed; the closing note of the issue reports the Martin & Moyce one.

use crate::common;
use rankine::sim::World;
use rankine::study::metrics::{interpolate, MARTIN_MOYCE};

/// Koshizuka & Oka 1996, (T, Z).
const KOSHIZUKA_OKA: [(f64, f64); 9] = [
    (0.0, 1.0),
    (0.381, 1.111),
    (0.769, 1.252),
    (1.153, 1.505),
    (1.537, 1.892),
    (1.935, 2.241),
    (2.323, 2.615),
    (2.719, 3.003),
    (3.096, 3.624),
];

#[test]
fn front_position_matches_measured_data() {
    let scene = common::shipped("martin_moyce.toml");
    let (a, g, r): (f64, f64, f64) = (0.1, 9.81, scene.particle_radius);
    let mut world = World::new(&scene).expect("world");
    let mut worst: f64 = 0.0;
    let mut report = Vec::new();
    // Every measured time of either experiment up to T = 3.
    let mut times: Vec<f64> = MARTIN_MOYCE
        .iter()
        .chain(&KOSHIZUKA_OKA)
        .map(|d| d.0)
        .filter(|&t| t > 0.0 && t <= 3.0)
        .collect();
    times.sort_by(|a, b| a.partial_cmp(b).unwrap());
    for tt in times {
        let t = tt / (2.0 * g / a).sqrt();
        while world.time() < t - 1e-9 {
            world.step(t - world.time()).expect("stable");
        }
        let f = world.frame_fields().expect("fields");
        let z = (f.x.iter().map(|x| x.x as f64).fold(f64::MIN, f64::max) + r) / a;
        // Ritter's inviscid shallow-water solution bounds the front: Z < 1 + 2T.
        assert!(
            z < 1.0 + 2.0 * tt,
            "front ahead of the Ritter bound at T = {tt}"
        );
        let errors: Vec<(&str, f64)> = [("M&M", &MARTIN_MOYCE[..]), ("K&O", &KOSHIZUKA_OKA[..])]
            .iter()
            .filter_map(|(name, d)| interpolate(d, tt).map(|zm| (*name, (z - zm) / zm)))
            .collect();
        let nearest = errors.iter().map(|e| e.1.abs()).fold(f64::MAX, f64::min);
        worst = worst.max(nearest);
        let detail: Vec<String> = errors
            .iter()
            .map(|(n, e)| format!("{n} {:+.1} %", 100.0 * e))
            .collect();
        report.push(format!("T {tt:.3}: Z {z:.3} ({})", detail.join(", ")));
    }
    println!("dam break front: {}", report.join("; "));
    assert!(
        worst < 0.15,
        "front error {:.1} % against the nearer experiment: {}",
        100.0 * worst,
        report.join("; ")
    );
}
