//! The whitewater stage (Ihmsen et al. 2012 as a post-process, `rankine whitewater`): same
//! output at any thread count and after a kill -9 and resume; ballistic spray; bubbles that
//! rise and end as foam on the surface of a still tank; no diffuse particle inside a solid;
//! more whitewater from faster impacts.

use crate::common;
use rankine::io::ply::ParticleVertex;
use rankine::io::ply::PointCloud;
use rankine::whitewater::advect::{advance, Interval};
use rankine::whitewater::colliders::Colliders;
use rankine::whitewater::diffuse::{Diffuse, Kind};
use rankine::whitewater::fluid::FluidFrame;
use rankine::whitewater::{self, WhitewaterParams};
use rankine::{CacheDir, Real, Vec3};
use std::path::Path;

/// A block of 1,000 particles thrown at `speed` m/s against the far wall of a tank, past a
/// box standing in its way.
fn throw_scene(speed: f64) -> String {
    format!(
        r#"
name = "throw"
particle_radius = 0.01
[output]
fps = 25.0
end_time = 0.4
[[fluid]]
shape = "box"
min = [0.02, 0.05, 0.02]
max = [0.22, 0.25, 0.22]
velocity = [{speed}, 0.0, 0.0]
[[boundary]]
shape = "container"
min = [0.0, 0.0, 0.0]
max = [0.8, 0.3, 0.5]
[[boundary]]
shape = "box"
min = [0.5, 0.1, 0.0]
max = [0.56, 0.2, 0.12]
"#
    )
}

fn simulate_throw(dir: &Path, speed: f64) -> std::path::PathBuf {
    let scene = common::write(dir, &format!("throw_{speed}.toml"), &throw_scene(speed));
    let cache = dir.join(format!("cache_{speed}"));
    let out = common::simulate(&scene, &cache, &[]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    cache
}

fn whitewater(cache: &Path, out: &Path, extra: &[&str]) -> std::process::Output {
    let mut args = vec![
        "whitewater",
        cache.to_str().unwrap(),
        "-o",
        out.to_str().unwrap(),
        "--quiet",
    ];
    args.extend_from_slice(extra);
    let o = common::rankine(&args);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    o
}

/// Bytes of every ww_NNNN.ply, by name.
fn outputs(out: &Path) -> Vec<(String, Vec<u8>)> {
    let mut v: Vec<_> = std::fs::read_dir(out.join("whitewater"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "ply"))
        .map(|p| {
            (
                p.file_name().unwrap().to_string_lossy().into_owned(),
                std::fs::read(&p).unwrap(),
            )
        })
        .collect();
    v.sort();
    v
}

/// Column `name` of OUT/whitewater/stats.csv.
fn column(out: &Path, name: &str) -> Vec<u64> {
    let text = std::fs::read_to_string(out.join("whitewater/stats.csv")).unwrap();
    let mut lines = text.lines();
    let k = lines
        .next()
        .unwrap()
        .split(',')
        .position(|c| c == name)
        .unwrap();
    lines
        .map(|l| l.split(',').nth(k).unwrap().parse().unwrap())
        .collect()
}

#[test]
fn same_output_at_one_and_two_threads_and_after_kill_and_resume() {
    let dir = common::tempdir();
    let cache = simulate_throw(dir.path(), 6.0);
    // More births than the defaults make so that the run lasts long enough to be killed.
    let config = common::write(dir.path(), "ww.toml", "[whitewater]\nrate_scale = 30.0\n");
    let cfg = ["--config", config.to_str().unwrap()];
    let one = dir.path().join("one");
    whitewater(&cache, &one, &[&["--threads", "1"][..], &cfg].concat());
    let two = dir.path().join("two");
    whitewater(&cache, &two, &[&["--threads", "2"][..], &cfg].concat());
    let reference = outputs(&one);
    assert_eq!(reference.len(), 11, "one whitewater frame per cached frame");
    assert!(
        column(&one, "born").iter().sum::<u64>() > 100,
        "the throw makes whitewater"
    );
    assert!(
        reference == outputs(&two),
        "1 and 2 threads give different bytes"
    );

    // A range first, then the rest: the second run continues from ww_0004.ply.
    let ranged = dir.path().join("ranged");
    whitewater(&cache, &ranged, &[&["--frames", "0..4"][..], &cfg].concat());
    let o = whitewater(&cache, &ranged, &cfg);
    assert!(String::from_utf8_lossy(&o.stdout).contains("6 whitewater frames written, 5 skipped"));
    assert!(
        reference == outputs(&ranged),
        "a run resumed after a range differs"
    );

    // kill -9 in the middle of a frame, then the same command again.
    let killed = dir.path().join("killed");
    let mut child = std::process::Command::new(env!("CARGO_BIN_EXE_rankine"))
        .args([
            "whitewater",
            cache.to_str().unwrap(),
            "-o",
            killed.to_str().unwrap(),
            "--quiet",
            "--threads",
            "1",
        ])
        .args(cfg)
        .spawn()
        .unwrap();
    let third = killed.join("whitewater/ww_0003.ply");
    let t0 = std::time::Instant::now();
    while !third.exists() && t0.elapsed().as_secs() < 120 {
        std::thread::sleep(std::time::Duration::from_millis(2));
    }
    child.kill().unwrap();
    child.wait().unwrap();
    let before = outputs(&killed).len();
    whitewater(&cache, &killed, &cfg);
    assert!(
        reference == outputs(&killed),
        "a run resumed after kill -9 (killed with {before} frames written) differs"
    );
}

/// A fluid frame of one particle at `x` (far from anything a test moves).
fn lone_fluid(x: [f32; 3]) -> FluidFrame {
    let mut v = [0.0f32; 11];
    v[..3].copy_from_slice(&x);
    let cloud = PointCloud {
        particles: vec![ParticleVertex(v, 0)],
        has: [true; 11],
        has_id: true,
        ..Default::default()
    };
    FluidFrame::new(&cloud, 0.04).unwrap()
}

fn no_solids() -> Colliders {
    let scene = common::scene(
        "name = \"empty\"\nparticle_radius = 0.01\n[output]\nend_time = 1.0\n[[fluid]]\nshape = \"box\"\nmin = [0.0, 0.0, 0.0]\nmax = [0.1, 0.1, 0.1]\n",
    );
    colliders(&scene, 0.04)
}

/// The solids of `scene` (static ones only here) for the leak test, with inside depth `depth` (m).
fn colliders(scene: &rankine::Scene, depth: f64) -> Colliders {
    let assets = rankine::Assets::load(scene).unwrap();
    let bodies = rankine::sim::solids::bodies::Bodies::new(scene, &assets).unwrap();
    Colliders::new(bodies, &[], depth).unwrap()
}

#[test]
fn spray_follows_a_ballistic_arc() {
    let fluid = lone_fluid([50.0, 50.0, 50.0]);
    let solids = no_solids();
    let p = WhitewaterParams::default();
    assert_eq!(p.spray_drag, 0.0, "spray is ballistic by default");
    let (x0, v0, g) = (
        Vec3::new(0.0, 0.0, 1.0),
        Vec3::new(2.0, -1.0, 3.0),
        Vec3::new(0.0, 0.0, -9.81),
    );
    let mut d = Diffuse {
        x: vec![x0],
        v: vec![v0],
        kind: vec![Kind::Spray],
        life: vec![3.0],
    };
    let (fps, frames) = (30.0, 15);
    for n in 0..frames {
        let w = Interval {
            a: &fluid,
            b: &fluid,
            t0: n as f64 / fps,
            dt: 1.0 / fps,
            gravity: g,
            r: 0.01,
            domain: (Vec3::splat(-100.0), Vec3::splat(100.0)),
            colliders: &solids,
        };
        advance(&mut d, &w, &p);
        d.quantize();
    }
    let t = frames as Real / fps as Real;
    let exact = x0 + v0 * t + g * (0.5 * t * t);
    let err = (d.x[0] - exact).length() / (exact - x0).length();
    // The issue's bound: within 1 % of the analytic position over 0.5 s.
    assert!(
        err < 0.01,
        "spray at {:?}, analytic {:?} ({:.2e} of the travel)",
        d.x[0],
        exact,
        err
    );
    assert_eq!(d.kind[0], Kind::Spray);
}

#[test]
fn bubbles_rise_and_end_as_foam_on_a_still_tank() {
    let dir = common::tempdir();
    let scene = common::write(
        dir.path(),
        "tank.toml",
        r#"
name = "still_tank"
particle_radius = 0.01
[output]
fps = 25.0
end_time = 1.2
[[fluid]]
shape = "box"
min = [0.0, 0.0, 0.0]
max = [0.3, 0.3, 0.16]
[[boundary]]
shape = "container"
min = [0.0, 0.0, 0.0]
max = [0.3, 0.3, 0.4]
"#,
    );
    let cache_dir = dir.path().join("cache");
    let out = common::simulate(&scene, &cache_dir, &[]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let cache = CacheDir::new(&cache_dir);
    let frame = |n: u64| FluidFrame::new(&cache.read_frame(n).unwrap(), 0.04).unwrap();
    let scene = cache.read_scene().unwrap().unwrap();
    let solids = colliders(&scene, 0.04);
    let p = WhitewaterParams::default();
    // Twenty-five bubbles 10 cm deep in the middle of the tank, at rest, from t = 0.4 s on
    // (the tank has settled from its seeding by then).
    let mut d = Diffuse::default();
    for i in 0..5 {
        for j in 0..5 {
            d.x.push(Vec3::new(
                0.11 + 0.02 * i as Real,
                0.11 + 0.02 * j as Real,
                0.05,
            ));
            d.v.push(Vec3::ZERO);
            d.kind.push(Kind::Bubble);
            d.life.push(3.0);
        }
    }
    let start: Vec<Real> = d.x.iter().map(|x| x.z).collect();
    let mut rose_by_half = false;
    for n in 10..30u64 {
        let (a, b) = (frame(n), frame(n + 1));
        let w = Interval {
            a: &a,
            b: &b,
            t0: n as f64 / 25.0,
            dt: 1.0 / 25.0,
            gravity: Vec3::new(0.0, 0.0, -9.81),
            r: 0.01,
            domain: (Vec3::splat(-1.0), Vec3::splat(1.0)),
            colliders: &solids,
        };
        advance(&mut d, &w, &p);
        d.quantize();
        if n == 13 {
            // After 0.16 s every bubble is higher than it started.
            rose_by_half = d.x.iter().zip(&start).all(|(x, z0)| x.z > z0 + 0.03);
        }
    }
    assert!(
        rose_by_half,
        "bubbles rise: {:?}",
        d.x.iter().map(|x| x.z).collect::<Vec<_>>()
    );
    assert_eq!(
        d.len(),
        25,
        "no bubble or foam particle is lost in a still tank within its lifetime"
    );
    assert!(
        d.kind.iter().all(|k| *k == Kind::Foam),
        "at the surface they are foam: {:?}",
        d.kind
    );
    // All foam within one particle diameter of the reconstructed surface of the last frame
    // (nearest mesh vertex; the surface is at least that close).
    let last = cache.read_frame(30).unwrap();
    let params = rankine::SurfaceParams {
        particle_radius: 0.01,
        ..Default::default()
    };
    let (mesh, _) = rankine::reconstruct(&last.positions(), &params);
    for x in &d.x {
        // Positions are Real (f32, or f64 with the `f64` feature); the cast is a no-op in one.
        #[allow(clippy::unnecessary_cast)]
        let p = x.to_array().map(|c| c as f32);
        let near = mesh
            .vertices
            .iter()
            .map(|v| ((v[0] - p[0]).powi(2) + (v[1] - p[1]).powi(2) + (v[2] - p[2]).powi(2)).sqrt())
            .fold(f32::MAX, f32::min);
        assert!(near <= 0.02, "foam at {x:?} is {near} m from the surface");
    }
}

#[test]
fn no_diffuse_particle_inside_a_solid_and_more_whitewater_from_faster_impacts() {
    let dir = common::tempdir();
    let mut born = Vec::new();
    let mut peaks = Vec::new();
    for speed in [4.0, 6.0, 8.0] {
        let cache_dir = simulate_throw(dir.path(), speed);
        let out = dir.path().join(format!("ww_{speed}"));
        whitewater(&cache_dir, &out, &[]);
        born.push(column(&out, "born").iter().sum::<u64>());
        let peak = |c: &str| column(&out, c).into_iter().max().unwrap();
        peaks.push([peak("spray"), peak("foam"), peak("bubbles")]);
        if speed == 8.0 {
            assert!(
                column(&out, "pushed_out").iter().sum::<u64>() > 0,
                "the leak test was exercised"
            );
        }
        // Every particle of every frame is outside both solids (the box and the tank's walls).
        let cache = CacheDir::new(&cache_dir);
        let scene = cache.read_scene().unwrap().unwrap();
        let solids = colliders(&scene, 1.0);
        for f in 0..=10u64 {
            let (d, _) =
                whitewater::read_frame(&whitewater::frame_path(&out.join("whitewater"), f))
                    .unwrap();
            for x in &d.x {
                let p = glam::DVec3::new(x.x as f64, x.y as f64, x.z as f64);
                for k in 0..solids.len() {
                    let dist = solids.distance(k, p, f as f64 / 25.0);
                    assert!(
                        dist >= 0.0,
                        "frame {f}: a diffuse particle at {x:?} is {dist} m inside solid {k}"
                    );
                }
            }
        }
    }
    assert!(
        born[0] < born[1] && born[1] < born[2],
        "births grow with the impact speed: {born:?}"
    );
    for t in 0..3 {
        assert!(
            peaks[0][t] < peaks[1][t] && peaks[1][t] < peaks[2][t],
            "the peak count of type {t} grows with the impact speed: {peaks:?}"
        );
    }
}
