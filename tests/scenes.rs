//! Every shipped scene parses, builds (meshes, VDB files, motions, emitters) and takes a few
//! steps without NaN, instability or fluid inside a solid.

use crate::common;

#[test]
fn every_shipped_scene_runs_a_few_steps() {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes");
    let mut names: Vec<String> = std::fs::read_dir(&dir)
        .unwrap()
        .filter_map(|e| {
            let n = e.unwrap().file_name().to_string_lossy().into_owned();
            n.ends_with(".toml").then_some(n)
        })
        .collect();
    names.sort();
    assert!(names.len() >= 11, "scenes are missing: {names:?}");
    for name in names {
        let scene = common::shipped(&name);
        let mut w = common::build(&scene).unwrap_or_else(|e| panic!("{name}: {e}"));
        for _ in 0..5 {
            w.step(0.002).unwrap_or_else(|e| panic!("{name}: {e}"));
        }
        let f = &w.state().fluid;
        assert!(f.x.iter().chain(&f.v).all(|v| v.is_finite()), "{name}: NaN");
        assert_eq!(
            w.inside_solids().unwrap(),
            0,
            "{name}: fluid inside a solid"
        );
        println!(
            "{name}: {} fluid, {} boundary particles, t = {:.4} s",
            w.particle_count(),
            w.boundary.len(),
            w.time()
        );
    }
}
