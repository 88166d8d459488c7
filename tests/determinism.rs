//! Reproducibility: the same scene gives bit-identical frames at any thread count, and a run
//! that becomes unstable stops with a clear message and keeps every good frame.

use crate::common;

const SCENE: &str = "particle_radius = 0.01\n[output]\nfps = 20\nend_time = 0.3\n[turbulence]\nmodel = \"rankine\"\n\
    [[fluid]]\nshape = \"box\"\nmin = [0, 0, 0]\nmax = [0.2, 0.2, 0.3]\n\
    [[boundary]]\nshape = \"container\"\nmin = [0, 0, 0]\nmax = [0.5, 0.2, 0.4]\n";

#[test]
fn frames_are_identical_at_one_and_two_threads() {
    identical_at_one_and_two_threads(SCENE);
}

/// The same with particle shifting on (`solver.shifting`): a per-particle map over the lists,
/// no reduction, so it must not depend on the thread count either.
#[test]
fn frames_are_identical_at_one_and_two_threads_with_shifting() {
    identical_at_one_and_two_threads(&format!("{SCENE}[solver]\nshifting = 4.0\n"));
}

fn identical_at_one_and_two_threads(text: &str) {
    let dir = common::tempdir();
    let scene = common::write(dir.path(), "s.toml", text);
    let mut frames = Vec::new();
    let mut stats = Vec::new();
    for threads in ["1", "2"] {
        let out = dir.path().join(format!("t{threads}"));
        let o = common::rankine(&[
            "simulate",
            scene.to_str().unwrap(),
            "-o",
            out.to_str().unwrap(),
            "--threads",
            threads,
            "--quiet",
        ]);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        frames.push(common::frame_bytes(&out));
        stats.push(common::stats_without_wall(&out));
    }
    assert_eq!(frames[0].len(), 7);
    assert!(
        frames[0] == frames[1],
        "frames differ between 1 and 2 threads"
    );
    assert_eq!(
        stats[0], stats[1],
        "stats.csv differs between 1 and 2 threads"
    );
}

#[test]
fn unstable_run_stops_clearly_and_keeps_good_frames() {
    let dir = common::tempdir();
    // A fixed step of 40 ms is far beyond what IISPH can take at r = 1 cm.
    let scene = common::write(
        dir.path(),
        "unstable.toml",
        &SCENE.replace("[turbulence]", "[solver]\ndt = 0.04\n[turbulence]"),
    );
    let out = dir.path().join("out");
    let o = common::simulate(&scene, &out, &[]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success(), "an unstable run must fail");
    assert!(
        err.contains("unstable") && err.contains("frame") && err.contains("Likely cause"),
        "{err}"
    );
    assert!(!err.contains("panicked"), "{err}");
    let frames = common::frame_bytes(&out);
    assert!(!frames.is_empty(), "frame 0 is kept");
    let cache = rankine::cache::CacheDir::new(&out);
    for f in cache.frames().unwrap() {
        let cloud = cache.read_frame(f).expect("every kept frame is readable");
        assert!(
            cloud
                .particles
                .iter()
                .all(|p| p.0.iter().all(|c| c.is_finite())),
            "frame {f} holds non-finite values"
        );
    }
}

/// The adaptive step respects the explicit-viscosity limit 0.125 (2r)^2 / nu: with nu = 0.1 m^2/s
/// at r = 1 cm that is 0.5 ms, four times below the default largest step.
#[test]
fn adaptive_step_respects_the_viscous_limit() {
    let dir = common::tempdir();
    let scene = common::write(
        dir.path(),
        "viscous.toml",
        &SCENE
            .replace(
                "[turbulence]",
                "[viscosity]\ncoefficient = 0.1\n[turbulence]",
            )
            .replace("end_time = 0.3", "end_time = 0.1"),
    );
    let out = dir.path().join("out");
    let o = common::simulate(&scene, &out, &[]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let stats = std::fs::read_to_string(out.join("stats.csv")).unwrap();
    let header: Vec<&str> = stats.lines().next().unwrap().split(',').collect();
    let col = header.iter().position(|&c| c == "dt_max").unwrap();
    let limit = 0.125 * 0.02f64.powi(2) / 0.1;
    for line in stats.lines().skip(2) {
        let dt: f64 = line.split(',').nth(col).unwrap().parse().unwrap();
        assert!(
            dt <= limit * (1.0 + 1e-6),
            "dt {dt} above the viscous limit {limit}"
        );
    }
}
