//! Resume: a run killed at any moment (SIGKILL) and restarted with --resume produces frames
//! bit-identical to an uninterrupted run; an existing cache is never overwritten by accident.

use crate::common;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

const SCENE: &str = "particle_radius = 0.01\n[output]\nfps = 30\nend_time = 0.5\n[turbulence]\nmodel = \"rankine\"\n\
    [[fluid]]\nshape = \"box\"\nmin = [0, 0, 0]\nmax = [0.3, 0.2, 0.3]\n\
    [[boundary]]\nshape = \"container\"\nmin = [0, 0, 0]\nmax = [0.8, 0.2, 0.4]\n";

#[test]
fn killed_run_resumes_bit_identically() {
    let dir = common::tempdir();
    let scene = common::write(dir.path(), "s.toml", SCENE);
    let reference = dir.path().join("reference");
    let o = common::simulate(&scene, &reference, &[]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));

    let resumed = dir.path().join("resumed");
    // Kill at three different moments: after a few frames, mid-way, and again after a resume.
    for kill_after_frames in [3, 8, 11] {
        let mut child = Command::new(env!("CARGO_BIN_EXE_rankine"))
            .args([
                "simulate",
                scene.to_str().unwrap(),
                "-o",
                resumed.to_str().unwrap(),
                "--quiet",
                "--resume",
            ])
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .expect("spawn");
        let frame = resumed
            .join("frames")
            .join(format!("frame_{kill_after_frames:04}.ply"));
        let start = Instant::now();
        while !frame.exists() && start.elapsed() < Duration::from_secs(120) {
            if child.try_wait().expect("poll").is_some() {
                break;
            }
            std::thread::sleep(Duration::from_millis(5));
        }
        let _ = child.kill(); // SIGKILL: no chance to clean up
        let _ = child.wait();
    }
    let o = common::simulate(&scene, &resumed, &["--resume"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert_same_frames_and_stats(&reference, &resumed, 16, "kill and resume");
    // No temporary files are left behind by the writer in the final cache.
    let leftovers: Vec<_> = std::fs::read_dir(resumed.join("frames"))
        .unwrap()
        .filter_map(|e| e.ok())
        .filter(|e| e.file_name().to_string_lossy().contains(".tmp-"))
        .collect();
    assert!(leftovers.is_empty(), "stray temporary files: {leftovers:?}");

    // Resuming a complete cache does nothing and succeeds; extending the end time continues it.
    let o = common::simulate(&scene, &resumed, &["--resume"]);
    assert!(o.status.success());
    assert!(String::from_utf8_lossy(&o.stdout).contains("already complete"));
    let o = common::simulate(&scene, &resumed, &["--resume", "--end-time", "0.6"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert_eq!(common::frame_bytes(&resumed).len(), 19);
}

#[test]
fn existing_cache_is_never_overwritten_without_a_flag() {
    let dir = common::tempdir();
    let scene = common::write(
        dir.path(),
        "s.toml",
        &SCENE.replace("end_time = 0.5", "end_time = 0.1"),
    );
    let out = dir.path().join("out");
    let o = common::simulate(&scene, &out, &[]);
    assert!(o.status.success());
    let before = common::frame_bytes(&out);
    let stats_before = std::fs::read(out.join("stats.csv")).unwrap();
    let o = common::simulate(&scene, &out, &[]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success());
    assert!(
        err.contains("already holds a frame cache")
            && err.contains("--resume")
            && err.contains("--force"),
        "{err}"
    );
    assert!(common::frame_bytes(&out) == before, "frames changed");
    assert_eq!(std::fs::read(out.join("stats.csv")).unwrap(), stats_before);
    // A different scene cannot be resumed into this cache.
    let other = common::write(
        dir.path(),
        "other.toml",
        &SCENE
            .replace("end_time = 0.5", "end_time = 0.1")
            .replace("particle_radius = 0.01", "particle_radius = 0.012"),
    );
    let o = common::simulate(&other, &out, &["--resume"]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        !o.status.success() && err.contains("different scene") && err.contains("particle_radius"),
        "{err}"
    );
    assert!(common::frame_bytes(&out) == before, "frames changed");
    // A truncated checkpoint is refused with the file named, and nothing is deleted.
    let ck = out.join("checkpoint.bin");
    let bytes = std::fs::read(&ck).unwrap();
    std::fs::write(&ck, &bytes[..bytes.len() / 2]).unwrap();
    let o = common::simulate(&scene, &out, &["--resume"]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        !o.status.success() && err.contains("checkpoint.bin") && err.contains("truncated"),
        "{err}"
    );
    assert!(common::frame_bytes(&out) == before, "frames changed");
    // Frames without the scene they came from are not touched by --resume either.
    std::fs::write(&ck, &bytes).unwrap();
    std::fs::rename(out.join("scene.toml"), out.join("scene.toml.bak")).unwrap();
    let o = common::simulate(&scene, &out, &["--resume"]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        !o.status.success() && err.contains("scene.toml") && err.contains("--force"),
        "{err}"
    );
    assert!(common::frame_bytes(&out) == before, "frames changed");
    std::fs::rename(out.join("scene.toml.bak"), out.join("scene.toml")).unwrap();
    // Frames past 0 without their checkpoint (deleted, say) are not recomputed by --resume:
    // another build's frames would be replaced.
    std::fs::rename(&ck, out.join("checkpoint.bak")).unwrap();
    let o = common::simulate(&scene, &out, &["--resume"]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        !o.status.success()
            && err.contains("checkpoint.bin")
            && err.contains("is missing")
            && err.contains("--force"),
        "{err}"
    );
    assert!(common::frame_bytes(&out) == before, "frames changed");
    assert_eq!(std::fs::read(out.join("stats.csv")).unwrap(), stats_before);
    std::fs::rename(out.join("checkpoint.bak"), &ck).unwrap();
    // A stats.csv whose columns this rankine neither writes nor extends (a newer rankine's) is
    // not continued under the wrong header.
    let stats = out.join("stats.csv");
    let text = String::from_utf8(stats_before.clone()).unwrap();
    let foreign = text.replacen(",kinetic_energy,", ",kinetic_energy_j,", 1);
    assert_ne!(foreign, text, "the header has a kinetic_energy column");
    std::fs::write(&stats, &foreign).unwrap();
    let o = common::simulate(&scene, &out, &["--resume", "--end-time", "0.2"]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        !o.status.success() && err.contains("stats.csv") && err.contains("kinetic_energy_j"),
        "{err}"
    );
    assert!(common::frame_bytes(&out) == before, "frames changed");
    assert_eq!(std::fs::read_to_string(&stats).unwrap(), foreign);
    std::fs::write(&stats, &stats_before).unwrap();
    // --force with a scene that cannot be built deletes nothing: the world is built before the
    // cache is cleared (here a fluid block thinner than a particle diameter).
    let unbuildable = common::write(
        dir.path(),
        "thin.toml",
        &SCENE
            .replace("end_time = 0.5", "end_time = 0.1")
            .replace("max = [0.3, 0.2, 0.3]", "max = [0.3, 0.2, 0.005]"),
    );
    let o = common::simulate(&unbuildable, &out, &["--force"]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        !o.status.success() && err.contains("produced no particles"),
        "{err}"
    );
    assert!(common::frame_bytes(&out) == before, "frames changed");
    assert_eq!(std::fs::read(&stats).unwrap(), stats_before);
    assert!(ck.exists() && out.join("scene.toml").exists());
    // --force starts over.
    let o = common::simulate(&scene, &out, &["--force"]);
    assert!(o.status.success());
    assert!(
        common::frame_bytes(&out) == before,
        "a forced rerun reproduces the same frames"
    );
}

/// The temporary files of a writer killed before its rename (a frame or a checkpoint can be
/// hundreds of MB) are deleted by the next run on the folder; files that only look alike stay.
#[test]
fn a_killed_writers_temporary_files_are_removed_by_the_next_run() {
    let dir = common::tempdir();
    let scene = common::write(
        dir.path(),
        "s.toml",
        &SCENE.replace("end_time = 0.5", "end_time = 0.1"),
    );
    let out = dir.path().join("out");
    assert!(common::simulate(&scene, &out, &[]).status.success());
    let planted = [
        out.join("frames/.frame_0004.ply.tmp-4242-000000007"),
        out.join(".checkpoint.bin.tmp-4242-000000008"),
        out.join(".stats.csv.tmp-17-123456789"),
    ];
    let alike = [
        out.join("frames/.frame_0004.ply.tmp-notes"),
        out.join("keep.tmp-1-000000009"),
        out.join(".checkpoint.bin.tmp-4242-12345"),
    ];
    for p in planted.iter().chain(&alike) {
        std::fs::write(p, b"partial").unwrap();
    }
    let o = common::simulate(&scene, &out, &["--resume", "--end-time", "0.2"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    for p in &planted {
        assert!(!p.exists(), "{} was left", p.display());
    }
    for p in &alike {
        assert!(p.exists(), "{} was deleted", p.display());
    }
}

#[test]
fn truncated_frame_is_reported_with_its_name() {
    let dir = common::tempdir();
    let scene = common::write(
        dir.path(),
        "s.toml",
        &SCENE.replace("end_time = 0.5", "end_time = 0.05"),
    );
    let out = dir.path().join("out");
    assert!(common::simulate(&scene, &out, &[]).status.success());
    let cache = rankine::cache::CacheDir::new(&out);
    let path = cache.frame_path(1);
    let bytes = std::fs::read(&path).unwrap();
    std::fs::write(&path, &bytes[..bytes.len() - 100]).unwrap();
    let err = cache.read_frame(1).unwrap_err().to_string();
    assert!(
        err.contains("frame_0001.ply") && err.contains("truncated"),
        "{err}"
    );
}

/// The refinement's potential induction carries per-particle state from step to step: the
/// vector potential psi, and with `turbulence.interval` the potentials summed since the last
/// give-back (`Fluid::pending`). The checkpoint keeps them, so a run
/// extended with `--resume --end-time` continues bit for bit, also when it stopped between two
/// give-backs (interval 7; without psi in the checkpoint the first resumed step would start
/// from psi = 0, without the sum it would give back nothing of the steps before the stop).
#[test]
fn resume_continues_the_potential_induction_bit_identically() {
    let dir = common::tempdir();
    let text = SCENE.replace(
        "model = \"rankine\"\n",
        "model = \"rankine\"\ninduction = \"potential\"\ninterval = 7\n",
    );
    assert!(text.contains("induction"));
    let (scene, reference, resumed) = reference_and_stopped_at_0_2_s(dir.path(), &text);
    assert_stopped_between_give_backs(&resumed, 7);
    let o = common::simulate(&scene, &resumed, &["--resume"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert_same_frames_and_stats(&reference, &resumed, 16, "resume");
}

/// The cache `resumed` stopped on a step between two give-backs of a refinement with
/// `turbulence.interval` = `interval` (its last stats.csv row's step count is not a multiple).
fn assert_stopped_between_give_backs(resumed: &std::path::Path, interval: u64) {
    let stats = std::fs::read_to_string(resumed.join("stats.csv")).unwrap();
    let steps: u64 = stats
        .lines()
        .last()
        .and_then(|l| l.split(',').nth(2))
        .and_then(|s| s.parse().ok())
        .expect("the steps column of stats.csv");
    assert_ne!(
        steps % interval,
        0,
        "the stop must fall between two give-backs ({steps} steps)"
    );
}

/// Writes `text` as a scene in `dir`, simulates it whole into `reference` and to 0.2 s only
/// into `resumed`; returns (scene, reference, resumed).
fn reference_and_stopped_at_0_2_s(
    dir: &std::path::Path,
    text: &str,
) -> (std::path::PathBuf, std::path::PathBuf, std::path::PathBuf) {
    let scene = common::write(dir, "s.toml", text);
    let reference = dir.join("reference");
    let o = common::simulate(&scene, &reference, &[]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let resumed = dir.join("resumed");
    let o = common::simulate(&scene, &resumed, &["--end-time", "0.2"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    (scene, reference, resumed)
}

#[test]
fn resume_between_two_refinements_continues_bit_identically() {
    // With `turbulence.interval` the loss summed since the last give-back (`Fluid::pending`)
    // waits in the checkpoint for several steps; a stop between two give-backs must not lose it.
    let dir = common::tempdir();
    let interval = 7;
    let text = SCENE.replace(
        "model = \"rankine\"\n",
        &format!("model = \"rankine\"\ninterval = {interval}\n"),
    );
    assert!(text.contains("interval"));
    let (scene, reference, resumed) = reference_and_stopped_at_0_2_s(dir.path(), &text);
    assert_stopped_between_give_backs(&resumed, interval);
    let o = common::simulate(&scene, &resumed, &["--resume"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert_same_frames_and_stats(&reference, &resumed, 16, "resume");
}

/// The caches `reference` and `resumed` hold the same `frames` frame files, byte for byte, and
/// the same stats.csv rows (wall time left out); `after` names what `resumed` went through.
fn assert_same_frames_and_stats(
    reference: &std::path::Path,
    resumed: &std::path::Path,
    frames: usize,
    after: &str,
) {
    let (a, b) = (common::frame_bytes(reference), common::frame_bytes(resumed));
    assert_eq!(a.len(), frames);
    assert_eq!(a.len(), b.len());
    for (fa, fb) in a.iter().zip(&b) {
        assert!(fa == fb, "{} differs after {after}", fa.0);
    }
    assert_eq!(
        common::stats_without_wall(reference),
        common::stats_without_wall(resumed)
    );
}

#[test]
fn resume_continues_moving_solids_and_nozzles_bit_identically() {
    // A nozzle (its jet advance lives in the checkpoint), a sink, a spinning paddle, a
    // keyframed ball and a free floating block (its rigid state lives in the checkpoint):
    // stopping after frame 6 and resuming must give the same frames and stats as one
    // uninterrupted run.
    let text = r#"
particle_radius = 0.01
[output]
fps = 30
end_time = 0.4
[[fluid]]
shape = "box"
min = [0.0, 0.0, 0.0]
max = [0.4, 0.3, 0.1]
[[boundary]]
shape = "container"
min = [0.0, 0.0, 0.0]
max = [0.6, 0.3, 0.5]
[[boundary]]
shape = "box"
min = [0.1, 0.13, 0.02]
max = [0.3, 0.17, 0.12]
[[boundary.motion]]
kind = "rotate"
angular_velocity = [0.0, 0.0, 4.0]
[[boundary]]
shape = "sphere"
center = [0.45, 0.15, 0.3]
radius = 0.04
[[boundary.motion]]
kind = "keyframes"
keys = [{ time = 0.0 }, { time = 0.2, translation = [0.0, 0.0, -0.15], rotation = [0.0, 0.0, 90.0] }, { time = 0.4, translation = [0.05, 0.0, -0.1] }]
[[boundary]]
shape = "box"
min = [0.32, 0.05, 0.12]
max = [0.42, 0.15, 0.2]
density = 600.0
[[emitter]]
shape = "circle"
center = [0.15, 0.15, 0.45]
direction = [0.0, 0.0, -1.0]
radius = 0.04
speed = 1.0
[[sink]]
shape = "box"
min = [0.5, 0.0, 0.0]
max = [0.6, 0.3, 0.1]
"#;
    let dir = common::tempdir();
    let scene = common::write(dir.path(), "moving.toml", text);
    let (whole, parts) = (dir.path().join("whole"), dir.path().join("parts"));
    let o = common::simulate(&scene, &whole, &[]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let o = common::simulate(&scene, &parts, &["--end-time", "0.2"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let o = common::simulate(&scene, &parts, &["--resume"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let (a, b) = (common::frame_bytes(&whole), common::frame_bytes(&parts));
    assert_eq!(a.len(), 13);
    assert_eq!(a.len(), b.len());
    for (fa, fb) in a.iter().zip(&b) {
        assert!(fa == fb, "{} differs after resume", fa.0);
    }
    let stats = common::stats_without_wall(&whole);
    assert_eq!(stats, common::stats_without_wall(&parts));
    // solids.csv: the pose of the three moving solids (paddle, keyframed ball, free block) at
    // each of the 13 frames, identical after the resume.
    let solids = std::fs::read_to_string(whole.join("solids.csv")).unwrap();
    assert_eq!(
        solids,
        std::fs::read_to_string(parts.join("solids.csv")).unwrap()
    );
    assert_eq!(solids.lines().count(), 1 + 13 * 3);
    let last = solids.lines().last().unwrap();
    println!("moving resume: last solids row {last}");
    assert!(last.starts_with("12,0.400000000,3,"), "{last}");
    let last = stats.last().unwrap();
    println!("moving resume: last stats row {last}");
    // The nozzle emitted (column emitted_particles) and nothing leaked (inside_solids).
    let cols: Vec<&str> = last.split(',').collect();
    let header: Vec<&str> = rankine::cache::stats::HEADER
        .split(',')
        .filter(|h| *h != "wall_seconds")
        .collect();
    let col = |name: &str| cols[header.iter().position(|h| *h == name).unwrap()];
    assert!(col("emitted_particles").parse::<u64>().unwrap() > 0);
    assert_eq!(col("inside_solids"), "0");
}

#[test]
fn resume_refuses_a_changed_asset_file() {
    // The cache records a fingerprint of every mesh and level set the scene reads; a resume
    // after the file changed would mix two geometries, so it is refused and nothing is touched.
    let dir = common::tempdir();
    let cube = std::fs::read_to_string(
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/assets/cube_test.obj"),
    )
    .unwrap();
    common::write(dir.path(), "obstacle.obj", &cube);
    let scene = common::write(
        dir.path(),
        "s.toml",
        r#"
particle_radius = 0.02
[output]
end_time = 0.2
[[fluid]]
shape = "box"
min = [0.0, 0.0, 0.0]
max = [0.3, 0.6, 0.3]
[[boundary]]
shape = "container"
min = [0.0, 0.0, 0.0]
max = [1.0, 0.6, 0.6]
[[boundary]]
shape = "mesh"
path = "obstacle.obj"
transform = { translation = [0.6, 0.3, 0.0] }
"#,
    );
    let out = dir.path().join("cache");
    let o = common::simulate(&scene, &out, &["--end-time", "0.1"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let before = common::frame_bytes(&out);
    common::write(dir.path(), "obstacle.obj", &format!("{cube}\n# edited\n"));
    let o = common::simulate(&scene, &out, &["--resume"]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success(), "a changed asset was accepted");
    assert!(
        err.contains("obstacle.obj") && err.contains("changed"),
        "{err}"
    );
    assert_eq!(before, common::frame_bytes(&out), "frames were touched");
    // Restoring the file lets the resume go on.
    common::write(dir.path(), "obstacle.obj", &cube);
    let o = common::simulate(&scene, &out, &["--resume"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
}

/// A cache whose stats.csv an older rankine wrote (without the last three columns, the energy
/// budget) resumes, and its old rows get empty fields for what was not measured: every row has
/// the header's width, so the next resume still finds the cache whole.
#[test]
fn a_cache_with_an_older_stats_header_resumes_with_rows_of_one_width() {
    let dir = common::tempdir();
    let scene = common::write(dir.path(), "s.toml", SCENE);
    let out = dir.path().join("cache");
    let o = common::simulate(&scene, &out, &["--end-time", "0.1"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let stats = out.join("stats.csv");
    let text = std::fs::read_to_string(&stats).unwrap();
    let width = text.lines().next().unwrap().split(',').count();
    let older: String = text
        .lines()
        .map(|l| l.split(',').take(width - 3).collect::<Vec<_>>().join(",") + "\n")
        .collect();
    std::fs::write(&stats, older).unwrap();
    for end in ["0.2", "0.3"] {
        let o = common::simulate(&scene, &out, &["--end-time", end, "--resume"]);
        assert!(
            o.status.success(),
            "resume to {end} s: {}",
            String::from_utf8_lossy(&o.stderr)
        );
    }
    let text = std::fs::read_to_string(&stats).unwrap();
    let rows: Vec<Vec<&str>> = text.lines().map(|l| l.split(',').collect()).collect();
    assert!(rows.iter().all(|r| r.len() == width), "rows of mixed width");
    assert_eq!(rows.len(), 1 + 10, "frames 0..=9 at 30 fps to 0.3 s");
    // Frames 0..=3 came from the older writer: their budget is empty, the new frames' is not.
    let old_row = &rows[1 + 3];
    let new_row = &rows[1 + 4];
    assert!(old_row[width - 3..].iter().all(|f| f.is_empty()));
    assert!(new_row[width - 3..]
        .iter()
        .all(|f| f.parse::<f64>().is_ok()));
}

/// A cache recorded before the Rankine sum's default became every 3rd step (its scene.toml
/// lacks the `# defaults` line) ran every step when its scene set no interval. Resuming it
/// with today's default would mix two simulations, so the resume is refused, naming the field
/// and the fix; with `interval = 1` set the same cache resumes as before.
#[test]
fn a_cache_from_the_every_step_default_is_not_resumed_at_every_third_step() {
    assert!(SCENE.contains("model = \"rankine\"\n") && !SCENE.contains("interval"));
    // A cache of generation 1 from a scene without an interval: no `# defaults` line.
    assert_every_step_cache_is_not_resumed_by_the_default(SCENE, "");
}

/// A cache of the potential induction recorded under generation 2 of the defaults (when it gave
/// back on every step, whatever the scene said) reads as `interval = 1`: a scene that sets no
/// interval (every 3rd step today) does not resume it, and one that sets 1 does.
#[test]
fn a_potential_cache_from_the_every_step_default_is_not_resumed_at_every_third_step() {
    let unset = SCENE.replace(
        "model = \"rankine\"\n",
        "model = \"rankine\"\ninduction = \"potential\"\n",
    );
    assert_every_step_cache_is_not_resumed_by_the_default(&unset, "# defaults 2\n");
}

/// Simulates `unset` (a scene with the refinement and no `turbulence.interval`) with
/// `interval = 1` to 0.2 s, rewrites the cache as an older build wrote it (the recorded scene's
/// `# defaults` line replaced by `header` and its interval line removed, the checkpoint's scene
/// fingerprint that of `unset`), and checks that `unset`
/// is refused on resume with the field and the fix, while the scene with `interval = 1`
/// resumes.
fn assert_every_step_cache_is_not_resumed_by_the_default(unset: &str, header: &str) {
    let dir = common::tempdir();
    let every_step = unset.replace(
        "model = \"rankine\"\n",
        "model = \"rankine\"\ninterval = 1\n",
    );
    assert_ne!(
        every_step, unset,
        "the scene has no [turbulence] model = \"rankine\" line"
    );
    let (_, _, resumed) = reference_and_stopped_at_0_2_s(dir.path(), &every_step);
    let recorded = resumed.join("scene.toml");
    let text = std::fs::read_to_string(&recorded).unwrap();
    assert!(
        text.contains("# defaults 3\n") && text.contains("interval = 1\n"),
        "{text}"
    );
    let older = text
        .replace("# defaults 3\n", header)
        .replace("interval = 1\n", "");
    std::fs::write(&recorded, older).unwrap();
    let unset = common::write(dir.path(), "unset.toml", unset);
    // The older build's checkpoint carries the fingerprint of the scene without the interval.
    let checkpoint = resumed.join("checkpoint.bin");
    let mut bytes = std::fs::read(&checkpoint).unwrap();
    let scene = rankine::load_scene(&unset).unwrap();
    let body = bytes.len() - 4;
    bytes[12..16].copy_from_slice(&rankine::simulate::scene_fingerprint(&scene).to_le_bytes());
    let crc = crc32fast::hash(&bytes[..body]);
    bytes[body..].copy_from_slice(&crc.to_le_bytes());
    std::fs::write(&checkpoint, bytes).unwrap();
    let o = common::simulate(&unset, &resumed, &["--resume"]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        !o.status.success(),
        "resumed a cache of another default: {err}"
    );
    assert!(
        err.contains("turbulence.interval") && err.contains("set turbulence.interval = 1"),
        "{err}"
    );
    let set = common::write(dir.path(), "set.toml", &every_step);
    let o = common::simulate(&set, &resumed, &["--resume"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
}
