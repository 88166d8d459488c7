//! Bad input: every malformed scene in tests/data/bad_scenes gives a clear error that names the
//! file (and line and field where there is one) and a non-zero exit, never a panic; nothing is
//! written. The first line of each file, `# expect: TEXT`, is the text the error must contain.

use crate::common;
use std::path::Path;

#[test]
fn every_bad_scene_is_rejected_with_a_clear_error() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/bad_scenes");
    let out = common::tempdir();
    let mut files: Vec<_> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .collect();
    files.sort();
    assert!(files.len() >= 15, "the corpus lost files");
    for path in files {
        let text = std::fs::read_to_string(&path).unwrap();
        let expect = text
            .lines()
            .next()
            .and_then(|l| l.strip_prefix("# expect: "))
            .unwrap_or_else(|| panic!("{} lacks an expect line", path.display()));
        let cache = out.path().join(path.file_stem().unwrap());
        let o = common::simulate(&path, &cache, &[]);
        let err = String::from_utf8_lossy(&o.stderr);
        let name = path.file_name().unwrap().to_string_lossy();
        assert!(!o.status.success(), "{name} was accepted");
        assert!(!err.contains("panicked"), "{name} panicked: {err}");
        assert!(
            err.contains(&*name),
            "{name}: the error does not name the file: {err}"
        );
        assert!(
            err.contains(expect),
            "{name}: expected `{expect}` in: {err}"
        );
        assert!(
            err.contains("fix") || err.contains("Fix"),
            "{name}: the error suggests no fix: {err}"
        );
        assert!(
            !cache.join("frames").join("frame_0000.ply").exists(),
            "{name}: a frame was written"
        );
    }
}

#[test]
fn missing_scene_file_and_bad_flags_are_reported() {
    let out = common::tempdir();
    let o = common::rankine(&[
        "simulate",
        "no/such/scene.toml",
        "-o",
        out.path().join("x").to_str().unwrap(),
    ]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        !o.status.success() && err.contains("no/such/scene.toml") && err.contains("cannot read"),
        "{err}"
    );
    let scene = common::shipped_path("hydrostatic.toml");
    let o = common::rankine(&[
        "simulate",
        scene.to_str().unwrap(),
        "-o",
        out.path().join("y").to_str().unwrap(),
        "--end-time=-1",
    ]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success() && err.contains("--end-time"), "{err}");
    assert!(!err.contains("panicked"));
}
