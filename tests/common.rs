//! Shared helpers: scenes from text, temporary folders, the rankine binary.

use rankine::scene::Scene;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// A scene parsed from TOML text (panics with the error if it is invalid).
pub fn scene(text: &str) -> Scene {
    rankine::scene::parse(text, Path::new("test.toml")).unwrap_or_else(|e| panic!("{e}"))
}

/// The world of `scene`, its mesh and VDB files loaded first (as `rankine simulate` does).
pub fn build(scene: &Scene) -> Result<rankine::sim::World, rankine::sim::BuildError> {
    let assets = rankine::scene::Assets::load(scene)?;
    rankine::sim::World::with_assets(scene, &assets)
}

/// A shipped scene from `scenes/`.
pub fn shipped(name: &str) -> Scene {
    let p = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("scenes")
        .join(name);
    rankine::scene::load(&p).unwrap_or_else(|e| panic!("{e}"))
}

/// Path of a shipped scene file.
pub fn shipped_path(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("scenes")
        .join(name)
}

/// Runs the `rankine` binary with `args`.
pub fn rankine(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_rankine"))
        .args(args)
        .env("RUST_LOG", "warn")
        .output()
        .expect("rankine runs")
}

/// `rankine simulate SCENE -o OUT --quiet EXTRA...`.
pub fn simulate(scene: &Path, out: &Path, extra: &[&str]) -> Output {
    let mut args = vec![
        "simulate",
        scene.to_str().unwrap(),
        "-o",
        out.to_str().unwrap(),
        "--quiet",
    ];
    args.extend_from_slice(extra);
    rankine(&args)
}

/// A fresh temporary folder (removed when dropped).
pub fn tempdir() -> tempfile::TempDir {
    tempfile::Builder::new()
        .prefix("rankine-test-")
        .tempdir()
        .expect("temp dir")
}

/// Writes `text` to `dir/name` and returns the path.
pub fn write(dir: &Path, name: &str, text: &str) -> PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, text).expect("write test file");
    p
}

/// The bytes of every frame file of a cache, in frame order.
pub fn frame_bytes(cache: &Path) -> Vec<(String, Vec<u8>)> {
    let mut names: Vec<_> = std::fs::read_dir(cache.join("frames"))
        .expect("frames folder")
        .map(|e| e.expect("entry").file_name().to_string_lossy().into_owned())
        .filter(|n| n.ends_with(".ply"))
        .collect();
    names.sort();
    names
        .into_iter()
        .map(|n| {
            (
                n.clone(),
                std::fs::read(cache.join("frames").join(&n)).expect("read frame"),
            )
        })
        .collect()
}

/// `stats.csv` without the (non-reproducible) `wall_seconds` column.
pub fn stats_without_wall(cache: &Path) -> Vec<String> {
    let text = std::fs::read_to_string(cache.join("stats.csv")).expect("stats.csv");
    let header: Vec<&str> = text.lines().next().expect("header").split(',').collect();
    let wall = header
        .iter()
        .position(|&c| c == "wall_seconds")
        .expect("wall_seconds column");
    text.lines()
        .map(|l| {
            l.split(',')
                .enumerate()
                .filter(|&(k, _)| k != wall)
                .map(|(_, v)| v)
                .collect::<Vec<_>>()
                .join(",")
        })
        .collect()
}

/// Advances `world` to time `t` (s), calling `each` after every step.
pub fn run_until(
    world: &mut rankine::sim::World,
    t: f64,
    mut each: impl FnMut(&rankine::sim::World),
) {
    while t - world.time() > 1e-9 {
        let left = t - world.time();
        world
            .step(left.min(1.0 / 30.0))
            .unwrap_or_else(|e| panic!("{e}"));
        each(world);
    }
}

/// Kinetic energy (J) of `scenes/hydrostatic.toml`, a column at rest, after 2 s, with `edit`
/// applied to the scene first.
pub fn column_energy_after_2_s(edit: impl FnOnce(&mut Scene)) -> f64 {
    let mut scene = shipped("hydrostatic.toml");
    edit(&mut scene);
    let mut w = rankine::sim::World::new(&scene).unwrap();
    run_until(&mut w, 2.0, |_| {});
    w.kinetic_energy()
}

/// A scene whose asset paths resolve against the shipped `scenes/` folder.
pub fn scene_with_assets(text: &str) -> Scene {
    let mut s = scene(text);
    s.base_dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes");
    s
}

/// A disc of fluid 0.3 m across and 0.03 m (three particles of r = 5 mm) thick, in
/// weightlessness, spinning rigidly at 3 rad/s about +z, with the `[turbulence]` table
/// `turbulence` (TOML lines).
pub fn spinning_disc(turbulence: &str) -> rankine::sim::World {
    let scene = scene(&format!(
        "particle_radius = 0.005\ngravity = [0.0, 0.0, 0.0]\n[output]\nend_time = 1.0\n\
         [turbulence]\n{turbulence}\n\
         [[fluid]]\nshape = \"box\"\nmin = [-0.15, -0.15, 0.0]\nmax = [0.15, 0.15, 0.03]\n"
    ));
    let mut w = rankine::sim::World::new(&scene).unwrap();
    let mut state = w.state().clone();
    let fluid = &mut state.fluid;
    let keep: Vec<bool> = fluid.x.iter().map(|x| x.x.hypot(x.y) <= 0.15).collect();
    fluid.retain(&keep);
    for (x, v) in fluid.x.iter().zip(fluid.v.iter_mut()) {
        *v = rankine::Vec3::new(-3.0 * x.y, 3.0 * x.x, 0.0);
    }
    w.restore(state).unwrap();
    w
}

/// Copies frames `0..n` of `cache` into the folder `to` (created) under the names `name(frame)`:
/// another tool's particle sequence.
pub fn copy_frames(cache: &Path, to: &Path, n: u64, name: impl Fn(u64) -> String) {
    std::fs::create_dir_all(to).expect("sequence folder");
    for f in 0..n {
        std::fs::copy(
            cache.join(format!("frames/frame_{f:04}.ply")),
            to.join(name(f)),
        )
        .expect("copy frame");
    }
}
