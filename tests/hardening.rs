//! Issue 13: ordinary mistakes end in a clear refusal, never in a mixed cache or a destroyed
//! input. One writer per output folder (released when the writer dies, `kill -9` included);
//! no command overwrites a file that is its own input; `--force` deletes only rankine's files.

use crate::common;
use rankine::lock::OutputLock;
use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

/// 8,000 particles in a tank: a few frames take seconds, long enough to collide with.
const LONG: &str = "particle_radius = 0.005\n[output]\nfps = 50\nend_time = 2.0\n\
    [[fluid]]\nshape = \"box\"\nmin = [0, 0, 0]\nmax = [0.2, 0.2, 0.2]\n\
    [[boundary]]\nshape = \"container\"\nmin = [0, 0, 0]\nmax = [0.4, 0.2, 0.3]\n";

const SHORT: &str = "particle_radius = 0.01\n[output]\nfps = 20\nend_time = 0.1\n\
    [[fluid]]\nshape = \"box\"\nmin = [0, 0, 0]\nmax = [0.2, 0.2, 0.2]\n\
    [[boundary]]\nshape = \"container\"\nmin = [0, 0, 0]\nmax = [0.4, 0.2, 0.3]\n";

fn stderr(o: &std::process::Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// Every file under `dir` with its bytes, sorted by path (lock files left out).
fn snapshot(dir: &Path) -> Vec<(String, Vec<u8>)> {
    let mut out = Vec::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                stack.push(p);
            } else if !p
                .file_name()
                .unwrap()
                .to_string_lossy()
                .starts_with(".rankine")
            {
                out.push((p.display().to_string(), std::fs::read(&p).unwrap()));
            }
        }
    }
    out.sort();
    out
}

#[test]
fn a_second_writer_is_refused_and_a_killed_writer_releases_the_folder() {
    let dir = common::tempdir();
    let long = common::write(dir.path(), "long.toml", LONG);
    let short = common::write(dir.path(), "short.toml", SHORT);
    let out = dir.path().join("cache");
    let mut first = Command::new(env!("CARGO_BIN_EXE_rankine"))
        .args([
            "simulate",
            long.to_str().unwrap(),
            "-o",
            out.to_str().unwrap(),
            "--quiet",
        ])
        .env("RUST_LOG", "error")
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    // Wait until the first writer holds the lock and has written frame 0.
    let start = Instant::now();
    while !out.join("frames/frame_0000.ply").exists() {
        assert!(
            start.elapsed() < Duration::from_secs(60),
            "first run never wrote frame 0"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
    for extra in [&["--force"][..], &["--resume"], &[]] {
        let o = common::simulate(&short, &out, extra);
        let err = stderr(&o);
        assert!(!o.status.success(), "second writer ({extra:?}) accepted");
        assert!(
            err.contains("is being written by pid")
                && err.contains(&first.id().to_string())
                && err.contains("long.toml"),
            "{err}"
        );
    }
    // The same for a mesh run into the cache folder (one writer per folder, whatever writes).
    let o = common::rankine(&[
        "mesh",
        out.to_str().unwrap(),
        "-o",
        out.to_str().unwrap(),
        "--quiet",
    ]);
    assert!(
        !o.status.success() && stderr(&o).contains("is being written by pid"),
        "{}",
        stderr(&o)
    );
    // kill -9: the operating system releases the lock; the cache resumes as the first scene.
    first.kill().unwrap();
    first.wait().unwrap();
    let recorded = std::fs::read_to_string(out.join("scene.toml")).unwrap();
    assert!(recorded.contains("particle_radius = 0.005"), "{recorded}");
    let o = common::simulate(&long, &out, &["--resume", "--end-time", "0.1"]);
    assert!(o.status.success(), "{}", stderr(&o));
}

#[test]
fn mesh_writers_share_a_folder_only_over_disjoint_frame_ranges() {
    let dir = common::tempdir();
    let scene = common::write(dir.path(), "s.toml", SHORT);
    let cache = dir.path().join("cache");
    assert!(common::simulate(&scene, &cache, &[]).status.success());
    let meshes = dir.path().join("meshes");
    let mesh = |frames: Option<&str>| {
        let mut args = vec![
            "mesh",
            cache.to_str().unwrap(),
            "-o",
            meshes.to_str().unwrap(),
            "--quiet",
        ];
        if let Some(f) = frames {
            args.extend(["--frames", f]);
        }
        common::rankine(&args)
    };
    {
        // This test process plays a farm task meshing frames 0..=1.
        let _held = OutputLock::frames(&meshes, 0, 1).unwrap();
        for refused in [None, Some("1..2"), Some("0")] {
            let o = mesh(refused);
            assert!(
                !o.status.success() && stderr(&o).contains("is being written by pid"),
                "{refused:?}: {}",
                stderr(&o)
            );
        }
        let o = mesh(Some("2"));
        assert!(o.status.success(), "{}", stderr(&o));
        assert!(meshes.join("fluid_0002.ply").exists() && !meshes.join("fluid_0000.ply").exists());
    }
    {
        // A whole-folder writer excludes every ranged one.
        let _held = OutputLock::exclusive(&meshes).unwrap();
        let o = mesh(Some("0"));
        assert!(
            !o.status.success() && stderr(&o).contains("is being written by pid"),
            "{}",
            stderr(&o)
        );
    }
    let o = mesh(None);
    assert!(o.status.success(), "{}", stderr(&o));
}

#[test]
fn simulate_never_overwrites_its_own_scene_or_foreign_files() {
    let dir = common::tempdir();
    let d = dir.path().join("shot");
    std::fs::create_dir(&d).unwrap();
    // The user's hand-written scene in the output folder, where the cache records its copy.
    let scene = common::write(&d, "scene.toml", SHORT);
    let before = snapshot(&d);
    let link = dir.path().join("link.toml");
    std::os::unix::fs::symlink(&scene, &link).unwrap();
    let dotted = d.join("..").join("shot").join("scene.toml");
    for input in [&scene, &link, &dotted] {
        for extra in [&["--force"][..], &["--resume"], &[]] {
            let o = common::simulate(input, &d, extra);
            let err = stderr(&o);
            assert!(
                !o.status.success() && err.contains("is an input of this run"),
                "{} {extra:?}: {err}",
                input.display()
            );
            assert_eq!(
                snapshot(&d),
                before,
                "{} {extra:?} touched the folder",
                input.display()
            );
        }
    }
    // The scene elsewhere, but the folder holds the user's own scene.toml: --force and --resume
    // refuse (it is not a scene rankine recorded), and nothing is deleted.
    let elsewhere = common::write(dir.path(), "s.toml", SHORT);
    for extra in ["--force", "--resume"] {
        let o = common::simulate(&elsewhere, &d, &[extra]);
        let err = stderr(&o);
        assert!(
            !o.status.success() && err.contains("was not written by rankine"),
            "{extra}: {err}"
        );
        assert_eq!(snapshot(&d), before);
    }
    // A folder of another program's frames: --force refuses to delete them.
    let other = dir.path().join("other");
    std::fs::create_dir_all(other.join("frames")).unwrap();
    common::write(
        &other.join("frames"),
        "frame_0000.ply",
        "ply\nformat ascii 1.0\nend_header\n",
    );
    let before = snapshot(&other);
    let o = common::simulate(&elsewhere, &other, &["--force"]);
    assert!(
        !o.status.success() && stderr(&o).contains("not a rankine particle frame"),
        "{}",
        stderr(&o)
    );
    assert_eq!(snapshot(&other), before);
    // rankine's own cache is still replaced by --force.
    let cache = dir.path().join("cache");
    assert!(common::simulate(&elsewhere, &cache, &[]).status.success());
    let o = common::simulate(&elsewhere, &cache, &["--force"]);
    assert!(o.status.success(), "{}", stderr(&o));
}

#[test]
fn mesh_never_overwrites_its_input_frames() {
    let dir = common::tempdir();
    let scene = common::write(dir.path(), "s.toml", SHORT);
    let cache = dir.path().join("cache");
    assert!(common::simulate(&scene, &cache, &[]).status.success());
    // Another tool's sequence named like rankine's meshes.
    let d = dir.path().join("seq");
    common::copy_frames(&cache, &d, 2, |f| format!("fluid_{f:04}.ply"));
    let link = dir.path().join("seq_link");
    std::os::unix::fs::symlink(&d, &link).unwrap();
    let before = snapshot(&d);
    let pattern = format!("{}/fluid_{{}}.ply", d.display());
    for out in [d.clone(), link.clone(), d.join("..").join("seq")] {
        for extra in [&["--force"][..], &[]] {
            let mut args = vec![
                "mesh",
                &pattern,
                "-o",
                out.to_str().unwrap(),
                "--particle-radius",
                "0.01",
                "--quiet",
            ];
            args.extend_from_slice(extra);
            let o = common::rankine(&args);
            let err = stderr(&o);
            assert!(
                !o.status.success() && err.contains("is the input particle frame"),
                "{} {extra:?}: {err}",
                out.display()
            );
            assert_eq!(
                snapshot(&d),
                before,
                "{} {extra:?} touched the inputs",
                out.display()
            );
        }
    }
}

/// The job scripts a `farm slurm --dry-run` prints (the files it would copy left out).
fn dry_run_scripts(stdout: &str) -> Vec<String> {
    let mut scripts: Vec<String> = Vec::new();
    let mut current: Option<String> = None;
    for line in stdout.lines() {
        if line.starts_with("# ==> ") || line.starts_with("# submission") {
            scripts.extend(current.take());
            if line.starts_with("# ==> ") && !line.ends_with("written at submission)") {
                current = Some(String::new());
            }
        } else if let Some(s) = current.as_mut() {
            s.push_str(line);
            s.push('\n');
        }
    }
    scripts.extend(current);
    scripts
}

#[test]
fn hostile_names_cannot_add_commands_to_farm_scripts() {
    let dir = common::tempdir();
    let hostile = "shot $(touch PWNED1) `touch PWNED2`; touch PWNED3 'q' \\\" & touch PWNED4";
    let scene = common::write(
        dir.path(),
        "s.toml",
        &format!("name = \"{hostile}\"\n{SHORT}"),
    );
    let pipe = common::write(
        dir.path(),
        "p.toml",
        &format!(
            "scene = \"{}\"\noutput = \"out $(touch PWNED5); x\"\n",
            scene.display()
        ),
    );
    let o = Command::new(env!("CARGO_BIN_EXE_rankine"))
        .args([
            "farm",
            "slurm",
            pipe.to_str().unwrap(),
            "--dry-run",
            "--binary",
            "/bin/echo",
        ])
        .current_dir(dir.path())
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    let scripts = dry_run_scripts(&String::from_utf8_lossy(&o.stdout));
    assert!(scripts.len() >= 2, "simulate and mesh jobs expected");
    for (k, text) in scripts.iter().enumerate() {
        // Everything before `set -eu` is the shebang, comments and #SBATCH directives.
        let head: Vec<&str> = text.lines().take_while(|l| *l != "set -eu").collect();
        assert!(head.iter().all(|l| l.starts_with('#')), "{text}");
        assert!(
            head.iter().filter(|l| l.starts_with("#SBATCH ")).count() >= 8,
            "{text}"
        );
        let path = dir.path().join(format!("job{k}.sh"));
        std::fs::write(&path, text).unwrap();
        let check = Command::new("bash").arg("-n").arg(&path).output().unwrap();
        assert!(
            check.status.success(),
            "bash -n: {}\n{text}",
            stderr(&check)
        );
        // Run it (the binary is /bin/echo): the hostile text must arrive as plain arguments.
        let run = Command::new("bash")
            .arg(&path)
            .env("SLURM_ARRAY_TASK_ID", "0")
            .current_dir(dir.path())
            .output()
            .unwrap();
        assert!(run.status.success(), "{}\n{text}", stderr(&run));
        let printed = String::from_utf8_lossy(&run.stdout);
        assert!(printed.contains("out $(touch PWNED5); x"), "{printed}");
    }
    let pwned: Vec<_> = std::fs::read_dir(dir.path())
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.starts_with("PWNED"))
        .collect();
    assert!(
        pwned.is_empty(),
        "the scripts ran injected commands: {pwned:?}"
    );
    // Names with a newline are refused where they are written: a study's name, a scene's name.
    let study = common::write(
        dir.path(),
        "st.toml",
        &format!(
            "name = \"x\\nrm -rf ~\"\nscene = \"{}\"\n[[variant]]\nname = \"a\"\n",
            common::write(dir.path(), "plain.toml", SHORT).display()
        ),
    );
    let o = common::rankine(&["farm", "slurm", study.to_str().unwrap(), "--dry-run"]);
    assert!(
        !o.status.success() && stderr(&o).contains("is not a folder name"),
        "{}",
        stderr(&o)
    );
    let scene = common::write(dir.path(), "nl.toml", &format!("name = \"a\\nb\"\n{SHORT}"));
    let o = common::simulate(&scene, &dir.path().join("c"), &[]);
    assert!(
        !o.status.success() && stderr(&o).contains("control character"),
        "{}",
        stderr(&o)
    );
}

#[test]
fn settings_are_checked_before_any_stage_runs() {
    let dir = common::tempdir();
    let scene = common::write(dir.path(), "s.toml", SHORT);
    let cache = dir.path().join("cache");
    assert!(common::simulate(&scene, &cache, &[]).status.success());
    let before = snapshot(&cache);
    // A command-line override is checked like the scene field, before anything is recorded.
    for extra in [
        &["--resume", "--end-time", "1e7"][..],
        &["--force", "--end-time", "1e7"],
    ] {
        let o = common::simulate(&scene, &cache, extra);
        let err = stderr(&o);
        assert!(
            !o.status.success() && err.contains("--end-time") && err.contains("output.end_time"),
            "{err}"
        );
        assert_eq!(snapshot(&cache), before, "{extra:?} changed the cache");
    }
    // A pipeline's [mesh] settings are checked before the simulation starts, by name.
    let out = dir.path().join("shot");
    let pipe = common::write(
        dir.path(),
        "p.toml",
        &format!(
            "scene = \"{}\"\noutput = \"{}\"\n[mesh]\nsmoothing_length = 2.0\ncube_size = 50.0\n",
            scene.display(),
            out.display()
        ),
    );
    for args in [
        &["run", pipe.to_str().unwrap(), "--quiet"][..],
        &["farm", "slurm", pipe.to_str().unwrap(), "--dry-run"],
    ] {
        let o = common::rankine(args);
        let err = stderr(&o);
        assert!(
            !o.status.success() && err.contains("p.toml") && err.contains("mesh.cube_size"),
            "{args:?}: {err}"
        );
        assert!(!out.exists(), "{args:?} started work");
    }
    // And its [blender] and [preview] settings.
    for (table, field) in [
        (
            "[blender]\nprogram = \"blender\"\n[preview]\nsize = [8, 4]\n",
            "preview.size",
        ),
        (
            "[blender]\nprogram = \"blender\"\n[preview]\nevery = 0\n",
            "preview.every",
        ),
        ("[blender]\nalembic = true\n", "program"),
        ("[preview]\nevery = 2\n", "needs a [blender] table"),
    ] {
        common::write(
            dir.path(),
            "p.toml",
            &format!(
                "scene = \"{}\"\noutput = \"{}\"\n{table}",
                scene.display(),
                out.display()
            ),
        );
        let o = common::rankine(&["run", pipe.to_str().unwrap(), "--quiet"]);
        let err = stderr(&o);
        assert!(
            !o.status.success() && err.contains("p.toml") && err.contains(field),
            "{table}: {err}"
        );
        assert!(!out.exists(), "{table} started work");
    }
}

/// `rankine run PIPE [--force]` in `dir`, asserting success; returns stdout.
fn run_pipeline(dir: &Path, pipe: &Path, extra: &[&str]) -> String {
    let o = Command::new(env!("CARGO_BIN_EXE_rankine"))
        .args(["run", pipe.to_str().unwrap(), "--quiet"])
        .args(extra)
        .current_dir(dir)
        .env("RUST_LOG", "warn")
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    String::from_utf8_lossy(&o.stdout).into_owned()
}

#[test]
fn meshes_follow_their_source_frames_and_settings() {
    let dir = common::tempdir();
    let scene = common::write(dir.path(), "s.toml", SHORT);
    let pipe_text = |mesh: &str| {
        format!(
            "scene = \"{}\"\noutput = \"shot\"\n[mesh]\n{mesh}",
            scene.display()
        )
    };
    let pipe = common::write(dir.path(), "p.toml", &pipe_text("smoothing_length = 2.0\n"));
    let meshes = dir.path().join("shot/meshes");
    let text = run_pipeline(dir.path(), &pipe, &[]);
    assert!(
        text.contains("3 meshes written (0 replacing stale ones)"),
        "{text}"
    );
    let text = run_pipeline(dir.path(), &pipe, &[]);
    assert!(
        text.contains("0 meshes written") && text.contains("3 skipped (current)"),
        "{text}"
    );
    // Other [mesh] settings: every mesh is remade.
    let first = std::fs::read(meshes.join("fluid_0002.ply")).unwrap();
    common::write(dir.path(), "p.toml", &pipe_text("smoothing_length = 2.5\n"));
    let text = run_pipeline(dir.path(), &pipe, &[]);
    assert!(
        text.contains("3 meshes written (3 replacing stale ones)"),
        "{text}"
    );
    assert_ne!(std::fs::read(meshes.join("fluid_0002.ply")).unwrap(), first);
    // A re-simulated cache (another scene, same frame count): the meshes are stale, and farm
    // status counts them as missing until they are remade.
    let cache = dir.path().join("shot/cache");
    let moved = SHORT.replace("max = [0.2, 0.2, 0.2]", "max = [0.2, 0.15, 0.2]");
    let moved_scene = common::write(dir.path(), "moved.toml", &moved);
    assert!(common::simulate(&moved_scene, &cache, &["--force"])
        .status
        .success());
    let status = common::rankine(&["farm", "status", dir.path().join("shot").to_str().unwrap()]);
    let status_text = String::from_utf8_lossy(&status.stdout);
    assert!(
        status_text.contains("meshes:     0/3 frames"),
        "{status_text}"
    );
    // `rankine mesh` of the cache into the shot's meshes with the pipeline's settings.
    let mesh = |extra: &[&str]| {
        let (c, m) = (cache.to_str().unwrap(), meshes.to_str().unwrap());
        let mut args = vec!["mesh", c, "-o", m, "--smoothing-length", "2.5"];
        args.extend_from_slice(extra);
        let o = common::rankine(&args);
        assert!(o.status.success(), "{}", stderr(&o));
        String::from_utf8_lossy(&o.stdout).into_owned()
    };
    let text = mesh(&[]);
    assert!(
        text.contains("3 meshes written (3 replacing stale ones)"),
        "{text}"
    );
    // A shorter shot with --force: meshes past its last frame are deleted.
    common::write(
        dir.path(),
        "s.toml",
        &SHORT.replace("end_time = 0.1", "end_time = 0.05"),
    );
    let text = run_pipeline(dir.path(), &pipe, &["--force"]);
    assert!(
        text.contains("2 meshes written") && text.contains("1 deleted (no source frame)"),
        "{text}"
    );
    assert!(!meshes.join("fluid_0002.ply").exists() && meshes.join("fluid_0001.ply").exists());
    // Ranged runs (farm chunks) delete orphans in their own range, and the chunk that ends the
    // shot those above it; a chunk before the end leaves the rest alone.
    for orphan in ["fluid_0003.ply", "fluid_0005.ply"] {
        std::fs::copy(meshes.join("fluid_0001.ply"), meshes.join(orphan)).unwrap();
    }
    let ranged = |range: &str| mesh(&["--frames", range]);
    let text = ranged("0..0");
    assert!(
        text.contains("0 deleted") && meshes.join("fluid_0005.ply").exists(),
        "{text}"
    );
    let text = ranged("1..1");
    assert!(text.contains("2 deleted (no source frame)"), "{text}");
    assert!(!meshes.join("fluid_0003.ply").exists() && !meshes.join("fluid_0005.ply").exists());
    // A file rankine did not write is never replaced without --force.
    std::fs::write(
        meshes.join("fluid_0001.ply"),
        "ply\nformat ascii 1.0\nend_header\n",
    )
    .unwrap();
    let o = common::rankine(&[
        "mesh",
        cache.to_str().unwrap(),
        "-o",
        meshes.to_str().unwrap(),
        "--quiet",
    ]);
    assert!(
        !o.status.success() && stderr(&o).contains("was not written by rankine"),
        "{}",
        stderr(&o)
    );
    assert_eq!(
        std::fs::read(meshes.join("fluid_0001.ply")).unwrap(),
        b"ply\nformat ascii 1.0\nend_header\n"
    );
}

#[test]
fn resume_verifies_every_file_it_relies_on() {
    let dir = common::tempdir();
    let scene = common::write(
        dir.path(),
        "s.toml",
        &SHORT.replace("end_time = 0.1", "end_time = 0.2"),
    );
    let cache = dir.path().join("cache");
    // Three frames and a checkpoint at frame 2, as a run killed there leaves them.
    assert!(common::simulate(&scene, &cache, &["--end-time", "0.1"])
        .status
        .success());
    let resume = || common::simulate(&scene, &cache, &["--resume"]);
    let damage = |what: &str, file: &str, f: &dyn Fn(&Path)| {
        let p = cache.join(file);
        let keep = std::fs::read(&p).ok();
        f(&p);
        let before = snapshot(&cache);
        let o = resume();
        let err = stderr(&o);
        assert!(
            !o.status.success() && err.contains("cannot resume") && err.contains(file),
            "{what}: {err}"
        );
        assert_eq!(
            snapshot(&cache),
            before,
            "{what}: the refusal changed the cache"
        );
        if let Some(bytes) = keep {
            std::fs::write(&p, bytes).unwrap();
        }
    };
    let truncate = |p: &Path| {
        let bytes = std::fs::read(p).unwrap();
        std::fs::write(p, &bytes[..bytes.len() - 7]).unwrap();
    };
    damage("truncated middle frame", "frames/frame_0001.ply", &truncate);
    damage("truncated last frame", "frames/frame_0002.ply", &truncate);
    damage("deleted middle frame", "frames/frame_0001.ply", &|p| {
        std::fs::remove_file(p).unwrap()
    });
    damage("truncated stats.csv", "stats.csv", &|p| {
        let text = std::fs::read_to_string(p).unwrap();
        std::fs::write(p, &text[..text.len() - 40]).unwrap();
    });
    // A checkpoint from another scene's cache is refused by name.
    let other = dir.path().join("other");
    let viscous = common::write(
        dir.path(),
        "v.toml",
        &format!("{SHORT}[viscosity]\nmodel = \"artificial\"\ncoefficient = 0.02\n"),
    );
    assert!(common::simulate(&viscous, &other, &["--end-time", "0.1"])
        .status
        .success());
    let own = std::fs::read(cache.join("checkpoint.bin")).unwrap();
    std::fs::copy(other.join("checkpoint.bin"), cache.join("checkpoint.bin")).unwrap();
    let o = resume();
    let err = stderr(&o);
    assert!(
        !o.status.success() && err.contains("checkpoint.bin") && err.contains("another scene"),
        "{err}"
    );
    // Whole again: the resume continues.
    std::fs::write(cache.join("checkpoint.bin"), own).unwrap();
    let o = resume();
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(cache.join("frames/frame_0004.ply").exists());
}

#[test]
fn impossible_sizes_are_refused_before_anything_is_allocated() {
    let dir = common::tempdir();
    let base = "particle_radius = 0.01\n[output]\nend_time = 1.0\n\
        [[fluid]]\nshape = \"box\"\nmin = [0, 0, 0]\nmax = [0.2, 0.2, 0.2]\n";
    let tank = "[[boundary]]\nshape = \"container\"\nmin = [0, 0, 0]\nmax = [0.4, 0.2, 0.3]\n";
    let cases = [
        ("300 m container", "[[boundary]]\nshape = \"container\"\nmin = [0, 0, 0]\nmax = [300, 300, 300]\n".to_string()),
        ("5000 m plane", format!("{tank}[[boundary]]\nshape = \"plane\"\npoint = [0, 0, -1]\nnormal = [0, 0, 1]\nsize = 5000.0\n")),
        ("999 m sphere", format!("{tank}[[boundary]]\nshape = \"sphere\"\ncenter = [0, 0, -1000]\nradius = 999.0\n")),
        ("10 m x 10 m nozzle at 10 m/s", format!("{tank}[[emitter]]\nshape = \"rectangle\"\ncenter = [0.1, 0.1, 0.25]\ndirection = [0, 0, -1]\nwidth = 10.0\nheight = 10.0\nspeed = 10.0\n")),
    ];
    for (what, solids) in cases {
        let scene = common::write(dir.path(), "s.toml", &format!("{base}{solids}"));
        let start = Instant::now();
        let o = common::simulate(&scene, &dir.path().join("out"), &["--force"]);
        let err = stderr(&o);
        assert!(
            !o.status.success() && err.contains("GB at its peak") && err.contains("Fix:"),
            "{what}: {err}"
        );
        // Refused from the scene alone: a build would take minutes and exhaust the machine.
        assert!(
            start.elapsed() < Duration::from_secs(20),
            "{what}: took {:?}",
            start.elapsed()
        );
        assert!(
            !dir.path().join("out/frames").exists(),
            "{what}: the cache was touched"
        );
    }
    // The limit can be set: a small scene under 50 MB is refused, and runs without the limit.
    let scene = common::write(dir.path(), "s.toml", &format!("{base}{tank}"));
    let limited = Command::new(env!("CARGO_BIN_EXE_rankine"))
        .args([
            "simulate",
            scene.to_str().unwrap(),
            "-o",
            dir.path().join("small").to_str().unwrap(),
            "--end-time",
            "0",
            "--quiet",
        ])
        .env("RANKINE_MAX_MEMORY_MB", "50")
        .output()
        .unwrap();
    assert!(
        !limited.status.success() && stderr(&limited).contains("0.1 GB are available"),
        "{}",
        stderr(&limited)
    );
    assert!(
        common::simulate(&scene, &dir.path().join("small"), &["--end-time", "0"])
            .status
            .success()
    );
    // Meshing: a grid or kernel that would swamp the machine, and unbounded counts.
    let cache = dir.path().join("small");
    for (flag, value, field) in [
        ("--cube-size", "0.001", "--cube-size"),
        ("--smoothing-length", "1000", "--smoothing-length"),
        (
            "--smoothing-iterations",
            "100000000",
            "--smoothing-iterations",
        ),
        ("--threads", "100000", "--threads"),
    ] {
        let o = common::rankine(&[
            "mesh",
            cache.to_str().unwrap(),
            "-o",
            dir.path().join("m").to_str().unwrap(),
            flag,
            value,
            "--quiet",
        ]);
        let err = stderr(&o);
        assert!(
            !o.status.success() && err.contains(field),
            "{flag} {value}: {err}"
        );
        assert!(!dir.path().join("m/fluid_0000.ply").exists());
    }
    // A grid within the bounds that does not fit the memory limit: refused with the estimate
    // and the flag to change, before the grid is allocated; the mesh already there is kept.
    let mesh = |limit_mb: Option<&str>| {
        let mut cmd = Command::new(env!("CARGO_BIN_EXE_rankine"));
        cmd.args(["mesh", cache.to_str().unwrap(), "-o"])
            .arg(dir.path().join("m"))
            .args(["--cube-size", "0.15", "--force", "--quiet"]);
        if let Some(mb) = limit_mb {
            cmd.env("RANKINE_MAX_MEMORY_MB", mb);
        }
        cmd.output().unwrap()
    };
    assert!(mesh(None).status.success());
    let kept = std::fs::read(dir.path().join("m/fluid_0000.ply")).unwrap();
    let o = mesh(Some("12"));
    let err = stderr(&o);
    assert!(
        !o.status.success()
            && err.contains("sampled blocks")
            && err.contains("12 MB are available")
            && err.contains("--cube-size")
            && err.contains("frame_0000.ply"),
        "{err}"
    );
    assert_eq!(
        std::fs::read(dir.path().join("m/fluid_0000.ply")).unwrap(),
        kept
    );
}

#[test]
fn meshing_refuses_a_particle_radius_the_data_contradicts() {
    let dir = common::tempdir();
    let scene = common::write(dir.path(), "s.toml", SHORT);
    let cache = dir.path().join("cache");
    assert!(common::simulate(&scene, &cache, &[]).status.success());
    let seq = dir.path().join("seq");
    common::copy_frames(&cache, &seq, 1, |f| format!("p_{f}.ply"));
    let pattern = format!("{}/p_{{}}.ply", seq.display());
    let mesh = |r: &str| {
        let out = dir.path().join(format!("m{r}"));
        common::rankine(&[
            "mesh",
            &pattern,
            "-o",
            out.to_str().unwrap(),
            "--particle-radius",
            r,
            "--quiet",
        ])
    };
    // The data has r = 0.01 m (spacing 0.02 m): ten times too large or too small is refused
    // with both numbers; the right radius meshes.
    for (r, fix) in [
        ("0.1", "--particle-radius 1.000e-2"),
        ("0.001", "larger --particle-radius"),
    ] {
        let o = mesh(r);
        let err = stderr(&o);
        assert!(
            !o.status.success() && err.contains("2.000e-2 m") == (r == "0.1") && err.contains(fix),
            "r {r}: {err}"
        );
        assert!(err.contains(&format!("particle radius {r} m")), "{err}");
    }
    assert!(mesh("0.01").status.success());
    // 25 coincident points: refused, not an empty mesh with exit 0.
    let co = dir.path().join("co");
    std::fs::create_dir(&co).unwrap();
    let mut f = std::fs::File::create(co.join("c_0.ply")).unwrap();
    let v = rankine::io::ply::ParticleVertex([0.5; 11], rankine::io::ply::NO_ID);
    rankine::io::ply::write_particles(&mut f, &[], &[v; 25], false).unwrap();
    drop(f);
    let o = common::rankine(&[
        "mesh",
        &format!("{}/c_{{}}.ply", co.display()),
        "-o",
        dir.path().join("mc").to_str().unwrap(),
        "--particle-radius",
        "0.01",
        "--quiet",
    ]);
    assert!(
        !o.status.success() && stderr(&o).contains("coincide"),
        "{}",
        stderr(&o)
    );
}

#[test]
fn a_failed_write_says_what_is_kept_and_that_resume_continues() {
    use std::os::unix::process::CommandExt;
    let dir = common::tempdir();
    let scene = common::write(dir.path(), "s.toml", SHORT);
    let cache = dir.path().join("cache");
    assert!(common::simulate(&scene, &cache, &["--end-time", "0.05"])
        .status
        .success());
    // A file-size limit between the frame (44 kB) and the checkpoint (52 kB) makes the next
    // frame's checkpoint write fail as a full disk would (EFBIG instead of ENOSPC).
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_rankine"));
    cmd.args([
        "simulate",
        scene.to_str().unwrap(),
        "-o",
        cache.to_str().unwrap(),
        "--resume",
        "--quiet",
    ]);
    unsafe {
        cmd.pre_exec(|| {
            libc::signal(libc::SIGXFSZ, libc::SIG_IGN);
            let r = libc::rlimit {
                rlim_cur: 48_000,
                rlim_max: 48_000,
            };
            libc::setrlimit(libc::RLIMIT_FSIZE, &r);
            Ok(())
        });
    }
    let o = cmd.output().unwrap();
    let err = stderr(&o);
    assert!(!o.status.success(), "the limited run succeeded");
    assert!(
        err.contains("could not write frame 2")
            && err.contains("Frames 0..=1 are complete")
            && err.contains("--resume to continue from frame 2"),
        "{err}"
    );
    // As the message says: the resume without the limit continues, to the same frames as a
    // straight run.
    let o = common::simulate(&scene, &cache, &["--resume"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let straight = dir.path().join("straight");
    assert!(common::simulate(&scene, &straight, &[]).status.success());
    assert_eq!(common::frame_bytes(&cache), common::frame_bytes(&straight));
}

#[test]
fn a_too_small_time_step_is_named_as_such() {
    let dir = common::tempdir();
    let scene = common::write(
        dir.path(),
        "s.toml",
        &format!("{SHORT}[solver]\ndt = 1e-7\n"),
    );
    let o = common::simulate(&scene, &dir.path().join("c"), &["--end-time", "0.05"]);
    let err = stderr(&o);
    assert!(
        !o.status.success() && err.contains("is too small") && !err.contains("too large"),
        "{err}"
    );
    // A sane fixed step of the same scene runs.
    let fine = common::write(
        dir.path(),
        "f.toml",
        &format!("{SHORT}[solver]\ndt = 0.001\n"),
    );
    assert!(
        common::simulate(&fine, &dir.path().join("f"), &["--end-time", "0.05"])
            .status
            .success()
    );
}

#[test]
fn a_study_probes_its_vdb_solids_before_it_starts() {
    let dir = common::tempdir();
    let scene = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/data/bad_scenes/vdb_oversized_count.toml");
    let study = common::write(
        dir.path(),
        "st.toml",
        &format!(
            "name = \"st\"\nscene = \"{}\"\n[[variant]]\nname = \"a\"\n",
            scene.display()
        ),
    );
    let out = dir.path().join("out");
    let o = common::rankine(&[
        "study",
        study.to_str().unwrap(),
        "-o",
        out.to_str().unwrap(),
        "--quiet",
    ]);
    let err = stderr(&o);
    assert!(
        o.status.code() == Some(1)
            && err.contains("oversized_count.vdb")
            && err.contains("asked for more memory"),
        "{:?}: {err}",
        o.status
    );
    assert!(!out.join("variants/a/frames").exists());
}

/// Meshes record their input: meshing another simulation's cache into a folder of meshes is
/// refused before anything is written (it would replace some as stale and delete the rest as
/// orphans), `--force` replaces them, and a shot folder moved as a whole keeps its meshes
/// current.
#[test]
fn meshes_of_another_cache_are_neither_replaced_nor_deleted_without_force() {
    let dir = common::tempdir();
    let (long, short) = (dir.path().join("a/cache"), dir.path().join("b/cache"));
    let scene_a = common::write(dir.path(), "a.toml", SHORT);
    let scene_b = common::write(
        dir.path(),
        "b.toml",
        &SHORT.replace("end_time = 0.1", "end_time = 0.05"),
    );
    assert!(common::simulate(&scene_a, &long, &[]).status.success());
    assert!(common::simulate(&scene_b, &short, &[]).status.success());
    let meshes = dir.path().join("a/meshes");
    let mesh = |cache: &Path, out: &Path, extra: &[&str]| {
        let mut args = vec!["mesh", cache.to_str().unwrap(), "-o", out.to_str().unwrap()];
        args.extend_from_slice(extra);
        common::rankine(&args)
    };
    let o = mesh(&long, &meshes, &[]);
    assert!(o.status.success(), "{}", stderr(&o));
    let before = snapshot(&meshes);
    assert_eq!(
        before.iter().filter(|(p, _)| p.ends_with(".ply")).count(),
        3,
        "{:?}",
        before.iter().map(|(p, _)| p).collect::<Vec<_>>()
    );
    // The other cache (frames 0 and 1 of its own simulation) into A's meshes: refused.
    let o = mesh(&short, &meshes, &[]);
    let err = stderr(&o);
    assert!(
        !o.status.success()
            && err.contains("another input")
            && err.contains("../cache")
            && err.contains("../../b/cache")
            && err.contains("--force"),
        "{err}"
    );
    assert!(snapshot(&meshes) == before, "meshes changed");
    // A pattern over A's own frames is another input too.
    let pattern = long.join("frames/frame_{}.ply");
    let (pattern, out) = (pattern.to_str().unwrap(), meshes.to_str().unwrap());
    let o = common::rankine(&["mesh", pattern, "-o", out, "--particle-radius", "0.01"]);
    assert!(
        !o.status.success() && stderr(&o).contains("another input"),
        "{}",
        stderr(&o)
    );
    assert!(snapshot(&meshes) == before, "meshes changed");
    // The shot folder moved as a whole: the same relative input, every mesh current.
    let moved = dir.path().join("moved");
    std::fs::rename(dir.path().join("a"), &moved).unwrap();
    let o = mesh(&moved.join("cache"), &moved.join("meshes"), &[]);
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(
        o.status.success() && text.contains("0 meshes written") && text.contains("3 skipped"),
        "{text}{}",
        stderr(&o)
    );
    // --force replaces them with B's and deletes the mesh B has no frame for.
    let o = mesh(&short, &moved.join("meshes"), &["--force"]);
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(
        o.status.success() && text.contains("2 meshes written") && text.contains("1 deleted"),
        "{text}{}",
        stderr(&o)
    );
    assert!(!moved.join("meshes/fluid_0002.ply").exists());
}

/// The chunk that ends a shot deletes meshes above its range only when their source frame is
/// still missing when it finishes: a simulation that went on meanwhile, and a chunk above that
/// meshed its new frames, keep their meshes (a farm meshing a shot while it is simulated).
#[test]
fn the_last_chunk_keeps_meshes_of_frames_simulated_while_it_ran() {
    use rankine::meshing::{self, Format, Input, MeshJob};
    let dir = common::tempdir();
    let cache = dir.path().join("cache");
    let scene = common::write(dir.path(), "s.toml", SHORT);
    assert!(common::simulate(&scene, &cache, &[]).status.success());
    // The cache as it was when the chunk started: frames 0 and 1 (frame 2 set aside).
    let frames = cache.join("frames");
    let (late, aside) = (
        frames.join("frame_0002.ply"),
        dir.path().join("frame_0002.ply"),
    );
    std::fs::rename(&late, &aside).unwrap();
    let meshes = dir.path().join("meshes");
    let job = MeshJob {
        input: Input::Cache(cache.clone()),
        output: meshes.clone(),
        format: Format::Ply,
        frames: Some((0, 1)),
        params: rankine::SurfaceParams::default(),
        force: false,
    };
    let late_mesh = meshes.join("fluid_0002.ply");
    let mut meshed = 0;
    let summary = meshing::run(&job, &rankine::StopToken::new(), &mut |p| {
        // After the chunk's last frame the simulation writes frame 2, and the chunk above
        // meshes it (here: a copy of this chunk's mesh of frame 1, a rankine mesh).
        if p.frame == 1 && meshed == 0 {
            std::fs::rename(&aside, &late).unwrap();
            std::fs::copy(meshes.join("fluid_0001.ply"), &late_mesh).unwrap();
            meshed += 1;
        }
    })
    .expect("the chunk meshes its range");
    assert_eq!((summary.written, summary.deleted), (2, 0));
    assert!(late_mesh.exists(), "the chunk above's mesh was deleted");
    // With frame 2 gone again, the same chunk deletes its mesh as an orphan.
    std::fs::remove_file(&late).unwrap();
    let summary = meshing::run(&job, &rankine::StopToken::new(), &mut |_| {}).unwrap();
    assert_eq!(summary.deleted, 1);
    assert!(!late_mesh.exists());
}
