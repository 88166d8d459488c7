//! `rankine farm`: the plan `--dry-run` prints (jobs, dependencies, frame chunks), refusals of
//! impossible requests, `farm status`, and the clean stop on SIGTERM that makes a simulation
//! job requeue-safe. The real scheduler is exercised by `tests/farm/run.sh`.

use crate::common;
use std::path::Path;
use std::process::{Command, Output};

fn rankine_in(cwd: &Path, args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_rankine"))
        .args(args)
        .current_dir(cwd)
        .env("RUST_LOG", "warn")
        .output()
        .expect("rankine runs")
}

fn repo(p: &str) -> String {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join(p)
        .to_string_lossy()
        .into_owned()
}

/// (name, sbatch command) of every submission line `NAME=$(sbatch ...)`.
fn submissions(out: &str) -> Vec<(String, String)> {
    out.lines()
        .filter_map(|l| {
            let (name, rest) = l.split_once("=$(")?;
            let cmd = rest.strip_suffix(')')?;
            cmd.starts_with("sbatch --parsable ")
                .then(|| (name.to_string(), cmd.to_string()))
        })
        .collect()
}

/// Every `--frames A..B` of the printed scripts.
fn frame_ranges(out: &str) -> Vec<(u64, u64)> {
    let mut r: Vec<(u64, u64)> = out
        .split("--frames ")
        .skip(1)
        .map(|s| {
            let range = s.split_whitespace().next().unwrap();
            let (a, b) = range.split_once("..").unwrap();
            (a.parse().unwrap(), b.parse().unwrap())
        })
        .collect();
    r.sort_unstable();
    r
}

/// `farm slurm --dry-run` of the default shot into `DIR/shot_out`, with `tail` appended to the
/// pipeline and `args` added, with a stand-in Blender (the farm only needs an executable file to
/// name): (DIR, pipeline, Blender, what it printed).
fn dry_run_shot(
    tail: &str,
    args: &[&str],
) -> (
    tempfile::TempDir,
    std::path::PathBuf,
    std::path::PathBuf,
    String,
) {
    use std::os::unix::fs::PermissionsExt;
    let dir = common::tempdir();
    let pipe = common::write(
        dir.path(),
        "shot.toml",
        &format!(
            "scene = \"{}\"\noutput = \"shot_out\"\n{tail}",
            repo("scenes/default_shot.toml")
        ),
    );
    let blender = common::write(dir.path(), "blender", "#!/bin/sh\n");
    std::fs::set_permissions(&blender, std::fs::Permissions::from_mode(0o755)).unwrap();
    let blender = std::fs::canonicalize(&blender).unwrap();
    let mut argv = vec!["farm", "slurm", pipe.to_str().unwrap(), "--dry-run"];
    argv.extend(["--blender", blender.to_str().unwrap()]);
    argv.extend(args);
    let o = rankine_in(dir.path(), &argv);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let text = String::from_utf8_lossy(&o.stdout).into_owned();
    (dir, pipe, blender, text)
}

#[test]
fn dry_run_of_a_shot_plans_simulate_then_mesh_chunks_covering_every_frame_once() {
    let (dir, _, blender, text) = dry_run_shot(
        "[mesh]\nformat = \"obj\"\nnormals = false\n",
        &["--chunk", "7", "--cpus", "3", "--partition", "render"],
    );
    let subs = submissions(&text);
    let names: Vec<&str> = subs.iter().map(|(n, _)| n.as_str()).collect();
    assert_eq!(names, ["simulate", "mesh", "assemble"], "{text}");
    assert!(!subs[0].1.contains("--dependency"), "{}", subs[0].1);
    assert!(
        subs[1].1.contains("--dependency=afterok:$simulate "),
        "{}",
        subs[1].1
    );
    assert!(
        subs[2].1.contains("--dependency=afterok:$mesh "),
        "{}",
        subs[2].1
    );

    // The default shot has 2 s at 25 fps: frames 0..=50, so 8 chunks of at most 7 frames.
    let ranges = frame_ranges(&text);
    assert_eq!(ranges.len(), 8, "{ranges:?}");
    assert!(text.contains("#SBATCH --array=0-7"), "{text}");
    let mut next = 0;
    for &(a, b) in &ranges {
        assert_eq!(
            a, next,
            "frames must follow on without gap or overlap: {ranges:?}"
        );
        assert!(b >= a && b - a < 7, "{ranges:?}");
        next = b + 1;
    }
    assert_eq!(next, 51, "{ranges:?}");

    // Absolute paths, the exact binary, explicit resources, requeue safety.
    let out_dir = dir.path().join("shot_out");
    let bin = std::fs::canonicalize(env!("CARGO_BIN_EXE_rankine")).unwrap();
    for line in text.lines().filter(|l| l.trim_start().starts_with("exec ")) {
        let program = line.trim_start()["exec ".len()..]
            .split(' ')
            .next()
            .unwrap();
        assert!(Path::new(program).is_absolute(), "{line}");
    }
    assert!(
        text.contains(&format!(
            "exec {} simulate {} -o {} --resume",
            bin.display(),
            std::fs::canonicalize(repo("scenes/default_shot.toml"))
                .unwrap()
                .display(),
            out_dir.join("cache").display()
        )),
        "{text}"
    );
    assert!(text.contains(&format!("-o {} --frames", out_dir.join("meshes").display())));
    assert!(
        text.contains("--format obj") && !text.contains("--normals"),
        "{text}"
    );
    for d in [
        "#SBATCH --cpus-per-task=3",
        "#SBATCH --partition=render",
        "#SBATCH --requeue",
        "#SBATCH --kill-on-invalid-dep=yes",
        "#SBATCH --time=1-00:00:00",
        "--threads 3",
    ] {
        assert!(text.contains(d), "missing `{d}` in\n{text}");
    }
    // Blender must fail the job when the import script fails.
    assert!(
        text.contains(&format!(
            "exec {} -b --python-exit-code 1 --python",
            blender.display()
        )),
        "{text}"
    );
    assert!(text.contains("#SBATCH --mem="), "{text}");
    assert!(!out_dir.exists(), "--dry-run must not write anything");
}

/// A shot with a `[whitewater]` table: one whitewater task after the simulation, beside the
/// meshing, the assembly after both, and the settings handed over in a file of their own.
#[test]
fn dry_run_of_a_shot_with_whitewater_schedules_it_after_the_simulation() {
    let (dir, pipe, _, text) = dry_run_shot("[whitewater]\nrate_scale = 50.0\nseed = 7\n", &[]);
    let subs = submissions(&text);
    let names: Vec<&str> = subs.iter().map(|(n, _)| n.as_str()).collect();
    assert_eq!(
        names,
        ["simulate", "mesh", "whitewater", "assemble"],
        "{text}"
    );
    assert!(
        subs[2].1.contains("--dependency=afterok:$simulate "),
        "{}",
        subs[2].1
    );
    assert!(
        subs[3]
            .1
            .contains("--dependency=afterok:$mesh:$whitewater "),
        "{}",
        subs[3].1
    );
    let out_dir = dir.path().join("shot_out");
    let config = out_dir.join("farm").join("whitewater.toml");
    assert!(
        text.contains(&format!(
            "whitewater {} -o {} --config {} --quiet",
            out_dir.join("cache").display(),
            out_dir.display(),
            config.display()
        )),
        "{text}"
    );
    // One task, not an array: its log is `whitewater.log`, not `whitewater_%a.log`.
    assert!(text.contains("/whitewater.log"), "{text}");
    assert!(!text.contains("whitewater_%a"), "{text}");
    assert!(!out_dir.exists(), "--dry-run must not write anything");

    // The file the job reads holds the pipeline's settings, and only them.
    let opts = rankine::farm::plan::PlanOptions {
        binary: env!("CARGO_BIN_EXE_rankine").into(),
        ..Default::default()
    };
    let plan = rankine::farm::plan::plan(&pipe, &opts).unwrap();
    let (_, body) = plan
        .files
        .iter()
        .find(|(p, _)| p.ends_with("whitewater.toml"))
        .expect("the plan writes the whitewater settings");
    #[derive(serde::Deserialize)]
    struct File {
        whitewater: rankine::whitewater::WhitewaterParams,
    }
    let file: File = toml::from_str(body).unwrap();
    let expected = rankine::whitewater::WhitewaterParams {
        rate_scale: 50.0,
        seed: 7,
        ..Default::default()
    };
    assert_eq!(file.whitewater, expected);
    assert_eq!(plan.whitewater, Some(expected));
}

#[test]
fn dry_run_of_a_study_is_one_array_task_per_variant_then_the_charts() {
    let dir = common::tempdir();
    let o = rankine_in(
        dir.path(),
        &[
            "farm",
            "slurm",
            &repo("tests/farm/study.toml"),
            "--dry-run",
            "--cpus",
            "1",
        ],
    );
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let subs = submissions(&text);
    let names: Vec<&str> = subs.iter().map(|(n, _)| n.as_str()).collect();
    assert_eq!(names, ["variants", "charts"], "{text}");
    assert!(subs[1].1.contains("--dependency=afterok:$variants "));
    assert!(text.contains("#SBATCH --array=0-2"), "{text}");
    let out = dir.path().join("out/studies/farm_ci");
    for v in ["iisph", "rankine", "dfsph"] {
        assert_eq!(
            text.matches(&format!("-o {} --variant {v} ", out.display()))
                .count(),
            1,
            "variant {v} in\n{text}"
        );
    }
    assert_eq!(text.matches("--charts-only").count(), 1, "{text}");
    assert!(!out.exists(), "--dry-run must not write anything");
}

#[test]
fn impossible_farm_requests_are_refused_with_the_fix() {
    let dir = common::tempdir();
    let pipe = repo("pipelines/default.toml");
    for (flag, value, needle) in [
        ("--chunk", "0", "--chunk 0"),
        ("--cpus", "0", "--cpus 0"),
        ("--time", "4h", "--time `4h`"),
        ("--mem", "0", "--mem 0"),
    ] {
        let o = rankine_in(
            dir.path(),
            &["farm", "slurm", &pipe, "--dry-run", flag, value],
        );
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(!o.status.success(), "{flag} {value} must be refused");
        assert!(
            err.contains(needle) && err.contains("fix:"),
            "{flag}: {err}"
        );
    }
    let o = rankine_in(dir.path(), &["farm", "slurm", "missing.toml", "--dry-run"]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success() && err.contains("missing.toml"), "{err}");
    let bad = common::write(
        dir.path(),
        "bad.toml",
        "scene = \"nope.toml\"\noutput = \"o\"\n",
    );
    let o = rankine_in(
        dir.path(),
        &["farm", "slurm", bad.to_str().unwrap(), "--dry-run"],
    );
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        !o.status.success()
            && err.contains("nope.toml")
            && err.contains("relative to the pipeline"),
        "{err}"
    );
    let o = rankine_in(
        dir.path(),
        &["farm", "status", dir.path().to_str().unwrap()],
    );
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success() && err.contains("fix:"), "{err}");
}

const SCENE: &str = "particle_radius = 0.01\n[output]\nfps = 20\nend_time = 1.5\n\
    [[fluid]]\nshape = \"box\"\nmin = [0, 0, 0]\nmax = [0.2, 0.2, 0.3]\n\
    [[boundary]]\nshape = \"container\"\nmin = [0, 0, 0]\nmax = [0.5, 0.2, 0.4]\n";

#[test]
fn sigterm_stops_a_simulation_on_a_complete_frame_and_it_resumes_identically() {
    let dir = common::tempdir();
    let scene = common::write(dir.path(), "s.toml", SCENE);
    let reference = dir.path().join("reference");
    let o = common::simulate(&scene, &reference, &[]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));

    let out = dir.path().join("stopped");
    let child = Command::new(env!("CARGO_BIN_EXE_rankine"))
        .args([
            "simulate",
            scene.to_str().unwrap(),
            "-o",
            out.to_str().unwrap(),
            "--quiet",
        ])
        .env("RUST_LOG", "warn")
        .stderr(std::process::Stdio::piped())
        .spawn()
        .expect("rankine starts");
    let third = out.join("frames").join("frame_0003.ply");
    let t0 = std::time::Instant::now();
    while !third.exists() {
        assert!(t0.elapsed().as_secs() < 120, "no frame 3 after 120 s");
        std::thread::sleep(std::time::Duration::from_millis(5));
    }
    // SAFETY: kill(2) on the pid of a child we own; no memory is involved.
    assert_eq!(unsafe { libc::kill(child.id() as i32, libc::SIGTERM) }, 0);
    let o = child.wait_with_output().expect("rankine ends");
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(
        o.status.code(),
        Some(143),
        "a stopped run exits 128 + SIGTERM: {err}"
    );
    let stopped_at: u64 = err
        .split("stopped on request after frame ")
        .nth(1)
        .and_then(|s| s.split(';').next())
        .and_then(|s| s.parse().ok())
        .unwrap_or_else(|| panic!("no stop message: {err}"));
    assert!(
        (3..30).contains(&stopped_at),
        "stopped after frame {stopped_at}"
    );
    let frames = rankine::cache::CacheDir::new(&out).frames().unwrap();
    assert_eq!(
        frames,
        (0..=stopped_at).collect::<Vec<_>>(),
        "the cache ends on the frame the message names"
    );

    let o = common::simulate(&scene, &out, &["--resume"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert_eq!(
        common::frame_bytes(&out),
        common::frame_bytes(&reference),
        "a stopped and resumed run is bit-identical to an uninterrupted one"
    );
}

/// A five-frame shot run locally with `rankine run` into `DIR/shot`: (DIR, pipeline, shot).
fn run_short_shot() -> (tempfile::TempDir, std::path::PathBuf, std::path::PathBuf) {
    run_short_shot_with("")
}

/// The same with `extra` appended to the pipeline (e.g. a `[whitewater]` table).
fn run_short_shot_with(extra: &str) -> (tempfile::TempDir, std::path::PathBuf, std::path::PathBuf) {
    let dir = common::tempdir();
    let scene = common::write(
        dir.path(),
        "s.toml",
        &SCENE.replace("end_time = 1.5", "end_time = 0.2"),
    );
    let pipe = common::write(
        dir.path(),
        "p.toml",
        &format!(
            "scene = \"{}\"\noutput = \"shot\"\n{extra}",
            scene.display()
        ),
    );
    let o = rankine_in(dir.path(), &["run", pipe.to_str().unwrap(), "--quiet"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let shot = dir.path().join("shot");
    (dir, pipe, shot)
}

/// `rankine farm status shot --check` in `dir`: (complete, what it printed).
fn status_check(dir: &Path) -> (bool, String) {
    let o = rankine_in(dir, &["farm", "status", "shot", "--check"]);
    let text = format!(
        "{}{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    );
    (o.status.success(), text)
}

#[test]
fn status_reports_what_a_shot_has_finished() {
    let (dir, _, shot) = run_short_shot();
    let (complete, text) = status_check(dir.path());
    assert!(complete, "{text}");
    assert!(text.contains("simulation: 5/5 frames, complete"), "{text}");
    assert!(text.contains("meshes:     5/5 frames, complete"), "{text}");

    std::fs::remove_file(shot.join("meshes").join("fluid_0002.ply")).unwrap();
    let (complete, text) = status_check(dir.path());
    assert!(!complete, "a missing mesh is incomplete: {text}");
    assert!(text.contains("meshes:     4/5 frames, missing 2"), "{text}");
}

/// With a farm record, `farm status` also checks the settings each mesh was made with: meshes
/// made with other `[mesh]` settings than the submitted ones count as missing.
#[test]
fn status_counts_meshes_made_with_other_settings_as_missing() {
    let (dir, pipe, shot) = run_short_shot();
    let status_with = |mesh: rankine::pipeline::MeshOptions| {
        let record = rankine::farm::slurm::Record {
            kind: rankine::farm::plan::Kind::Pipeline,
            source: pipe.clone(),
            name: "s".into(),
            output: shot.clone(),
            binary: env!("CARGO_BIN_EXE_rankine").into(),
            submitted_unix: 0,
            last_frames: vec![("s".into(), 4)],
            jobs: Vec::new(),
            mesh: Some(mesh),
            whitewater: None,
        };
        std::fs::create_dir_all(shot.join("farm")).unwrap();
        std::fs::write(
            shot.join("farm/jobs.json"),
            serde_json::to_string(&record).unwrap(),
        )
        .unwrap();
        let o = rankine_in(dir.path(), &["farm", "status", "shot", "--check"]);
        (
            o.status.success(),
            String::from_utf8_lossy(&o.stdout).into_owned(),
        )
    };
    let defaults = rankine::pipeline::MeshOptions::default();
    let (ok, text) = status_with(defaults.clone());
    assert!(
        ok && text.contains("meshes:     5/5 frames, complete"),
        "{text}"
    );
    let finer = rankine::pipeline::MeshOptions {
        cube_size: 0.4,
        ..defaults
    };
    let (ok, text) = status_with(finer);
    assert!(!ok && text.contains("meshes:     0/5 frames"), "{text}");
}

/// `farm status` reports the whitewater frames of a shot that has them; a frame whose
/// predecessor is gone makes every later frame stale (each is advected from the one before).
#[test]
fn status_reports_the_whitewater_frames() {
    let (dir, _, shot) = run_short_shot_with("[whitewater]\nrate_scale = 20.0\n");
    let (complete, text) = status_check(dir.path());
    assert!(complete, "{text}");
    assert!(text.contains("whitewater: 5/5 frames, complete"), "{text}");

    std::fs::remove_file(shot.join("whitewater").join("ww_0002.ply")).unwrap();
    let (complete, text) = status_check(dir.path());
    assert!(
        !complete,
        "a missing whitewater frame is incomplete: {text}"
    );
    assert!(
        text.contains("whitewater: 2/5 frames, missing 2..4"),
        "{text}"
    );
    assert!(text.contains("meshes:     5/5 frames, complete"), "{text}");
}
