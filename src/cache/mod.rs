//! The frame cache on disk, the only interface between the simulation and later stages:
//!
//! ```text
//! DIR/scene.toml            the scene as run (every default written out)
//! DIR/frames/frame_NNNN.ply binary little-endian PLY point cloud per output frame (frame 0 = t 0)
//! DIR/stats.csv             one row per frame (see `stats`)
//! DIR/checkpoint.bin        state after the last complete frame, for --resume
//! ```
//!
//! Every file is written atomically, in the order frame -> stats.csv -> checkpoint, so that the
//! checkpoint never points past a frame that is on disk. An existing cache is never overwritten
//! unless the caller asks for `--resume` (continue) or `--force` (start over).

pub mod atomic;
pub mod checkpoint;
pub mod stats;

use crate::io::ply::{self, ParticleVertex, PointCloud};
use crate::scene::Scene;
use crate::sim::{FrameFields, WorldState};
use checkpoint::Checkpoint;
use std::fs;
use std::io::BufReader;
use std::path::{Path, PathBuf};

/// A frame-cache problem, naming the file and the fix.
#[derive(Debug, thiserror::Error)]
pub enum CacheError {
    /// Input/output failure.
    #[error("{}: {source}", path.display())]
    Io {
        /// File or folder.
        path: PathBuf,
        /// Underlying error.
        source: std::io::Error,
    },
    /// The folder holds a cache and neither --resume nor --force was given.
    #[error("{} already holds a frame cache; nothing was changed. Fix: pass --resume to continue it, --force to delete it and start over, or choose another output folder", dir.display())]
    Exists {
        /// Cache folder.
        dir: PathBuf,
    },
    /// The scene differs from the one the cache was made with.
    #[error("{} was simulated from a different scene ({detail}); resuming would mix two simulations. Fix: run with --force to start over, or write to another output folder", dir.display())]
    SceneChanged {
        /// Cache folder.
        dir: PathBuf,
        /// What differs.
        detail: String,
    },
    /// `--force` would delete files that rankine did not write.
    #[error("{} was not written by rankine ({message}); --force deletes only rankine's own cache, so nothing was deleted. Fix: choose an empty or new output folder, or move that file away yourself", path.display())]
    Foreign {
        /// The file that is not ours.
        path: PathBuf,
        /// Why it is not recognised.
        message: String,
    },
    /// An input of the command is one of the files the cache would write.
    #[error("{} is an input of this run ({what}) and also a file the cache in {} writes; it would be overwritten. Fix: keep inputs outside the output folder's cache files (e.g. move the scene next to it, not as DIR/scene.toml), or choose another output folder", path.display(), dir.display())]
    InputInCache {
        /// The input file.
        path: PathBuf,
        /// What it is ("the scene", "asset `mesh.obj`").
        what: String,
        /// Cache folder.
        dir: PathBuf,
    },
    /// Files a resume needs are missing or damaged.
    #[error("{}: cannot resume: the checkpoint is at frame {frame}, and these files up to it are missing or damaged:\n  {files}\nNothing was changed. Fix: restore them from a backup, or run with --force to start over", dir.display())]
    Damaged {
        /// Cache folder.
        dir: PathBuf,
        /// Frame of the checkpoint.
        frame: u64,
        /// One line per damaged file, with what is wrong.
        files: String,
    },
    /// A cache file is unreadable or corrupt.
    #[error("{}: {message}. Fix: {fix}", path.display())]
    Corrupt {
        /// File.
        path: PathBuf,
        /// What is wrong.
        message: String,
        /// How to fix it.
        fix: String,
    },
}

/// The first line of a solid render mesh in `solids/` (an OBJ comment).
pub const SOLID_MESH_HEADER: &str =
    "rankine solid mesh: rest placement in metres; solids.csv maps it to the world";

/// Whether `path` is a `solids.csv` (or a copy of one): it starts with
/// [`stats::SOLIDS_HEADER`].
pub fn is_solids_table(path: &Path) -> bool {
    let mut head = [0u8; 64];
    let n = fs::File::open(path)
        .and_then(|mut f| std::io::Read::read(&mut f, &mut head))
        .unwrap_or(0);
    head[..n].starts_with(stats::SOLIDS_HEADER.as_bytes())
}

/// Whether `path` starts with [`SOLID_MESH_HEADER`].
pub fn is_solid_mesh(path: &Path) -> bool {
    let mut head = [0u8; 128];
    let n = fs::File::open(path)
        .and_then(|mut f| std::io::Read::read(&mut f, &mut head))
        .unwrap_or(0);
    head[..n].starts_with(format!("# {SOLID_MESH_HEADER}").as_bytes())
}

fn io_err(path: &Path) -> impl FnOnce(std::io::Error) -> CacheError + '_ {
    move |source| CacheError::Io {
        path: path.to_path_buf(),
        source,
    }
}

/// How a scene recorded by rankine begins (followed by the version).
const SCENE_HEADER: &str = "# The scene as run by rankine";

/// The header line that names the generation of defaults a recorded scene was run under
/// (followed by the number). Scenes recorded without it ran under generation 1, where an unset
/// `turbulence.interval` meant every step; from generation 2 it means
/// [`crate::scene::DEFAULT_INTERVAL`] for the Rankine sum, and from generation 3 for the
/// potential induction too (which under generation 2 gave back on every step).
const DEFAULTS_HEADER: &str = "# defaults";

/// The generation of defaults this build runs under ([`DEFAULTS_HEADER`]).
const DEFAULTS_GENERATION: u32 = 3;

/// `scene`, recorded under the generation of defaults `generation`, with what it ran under
/// today's names. Generation 1 gave back every step when the scene set no interval, and
/// generation 2 did so under the potential induction: such a scene reads as `interval = 1`, so
/// that the scene of today (every 3rd step) does not resume it unnoticed.
pub fn scene_as_run(mut scene: Scene, generation: u32) -> Scene {
    let t = &mut scene.turbulence;
    let every_step =
        generation < 2 || (generation < 3 && t.induction == crate::scene::Induction::Potential);
    if every_step && t.interval.is_none() && t.give_back_interval() != 1 {
        t.interval = Some(1);
    }
    scene
}

/// Paths of a cache folder.
#[derive(Clone, Debug)]
pub struct CacheDir {
    root: PathBuf,
}

impl CacheDir {
    /// The cache at `root`.
    pub fn new(root: impl Into<PathBuf>) -> Self {
        Self { root: root.into() }
    }
    /// Cache folder.
    pub fn root(&self) -> &Path {
        &self.root
    }
    /// `DIR/frames`.
    pub fn frames_dir(&self) -> PathBuf {
        self.root.join("frames")
    }
    /// `DIR/frames/frame_NNNN.ply`.
    pub fn frame_path(&self, frame: u64) -> PathBuf {
        self.frames_dir().join(format!("frame_{frame:04}.ply"))
    }
    /// `DIR/stats.csv`.
    pub fn stats_path(&self) -> PathBuf {
        self.root.join("stats.csv")
    }
    /// `DIR/scene.toml`.
    pub fn scene_path(&self) -> PathBuf {
        self.root.join("scene.toml")
    }
    /// `DIR/checkpoint.bin`.
    pub fn checkpoint_path(&self) -> PathBuf {
        self.root.join("checkpoint.bin")
    }

    /// Frame numbers present in `DIR/frames`, sorted.
    pub fn frames(&self) -> Result<Vec<u64>, CacheError> {
        let dir = self.frames_dir();
        if !dir.exists() {
            return Ok(Vec::new());
        }
        let mut out = Vec::new();
        for e in fs::read_dir(&dir).map_err(io_err(&dir))? {
            let e = e.map_err(io_err(&dir))?;
            let name = e.file_name().to_string_lossy().into_owned();
            if let Some(n) = name
                .strip_prefix("frame_")
                .and_then(|s| s.strip_suffix(".ply"))
            {
                if let Ok(n) = n.parse() {
                    out.push(n);
                }
            }
        }
        out.sort_unstable();
        Ok(out)
    }

    /// True when the folder holds any file of a cache.
    pub fn is_populated(&self) -> Result<bool, CacheError> {
        Ok(self.stats_path().exists()
            || self.checkpoint_path().exists()
            || self.scene_path().exists()
            || !self.frames()?.is_empty())
    }

    /// Deletes the temporary files that a killed writer left in the cache's folders
    /// ([`atomic::remove_temporaries`]); returns how many. Only under the folder's lock.
    pub fn remove_temporaries(&self) -> Result<usize, CacheError> {
        let mut removed = 0;
        for dir in [
            self.root.to_path_buf(),
            self.frames_dir(),
            self.solid_meshes_dir(),
        ] {
            removed += atomic::remove_temporaries(&dir).map_err(io_err(&dir))?;
        }
        Ok(removed)
    }

    /// Deletes the files of a cache (and nothing else the folder may hold).
    pub fn clear(&self) -> Result<(), CacheError> {
        for p in self.solid_meshes()? {
            if is_solid_mesh(&p) {
                fs::remove_file(&p).map_err(io_err(&p))?;
            }
        }
        let _ = fs::remove_dir(self.solid_meshes_dir()); // only when empty
        for f in self.frames()? {
            let p = self.frame_path(f);
            fs::remove_file(&p).map_err(io_err(&p))?;
        }
        for p in [
            self.stats_path(),
            self.checkpoint_path(),
            self.scene_path(),
            self.solids_path(),
        ] {
            if p.exists() {
                fs::remove_file(&p).map_err(io_err(&p))?;
            }
        }
        Ok(())
    }

    /// Refuses when a file the cache writes or deletes is one of `inputs` (label, path): the
    /// scene file or an asset, also reached through a symbolic link or `..`.
    pub fn check_inputs_outside(&self, inputs: &[(String, PathBuf)]) -> Result<(), CacheError> {
        let Ok(root) = fs::canonicalize(&self.root) else {
            return Ok(()); // no folder yet, so no file of it can be an input
        };
        let frames = root.join("frames");
        let written = ["scene.toml", "stats.csv", "solids.csv", "checkpoint.bin"];
        for (what, input) in inputs {
            let Ok(path) = fs::canonicalize(input) else {
                continue;
            };
            let in_root = path.parent() == Some(root.as_path())
                && path
                    .file_name()
                    .is_some_and(|n| written.iter().any(|w| n == *w));
            let in_frames = path.parent() == Some(frames.as_path())
                && path.file_name().is_some_and(|n| {
                    let n = n.to_string_lossy();
                    n.starts_with("frame_") && n.ends_with(".ply")
                });
            let in_solids = path.parent() == Some(root.join("solids").as_path())
                && path.extension().is_some_and(|x| x == "obj");
            if in_root || in_frames || in_solids {
                return Err(CacheError::InputInCache {
                    path: input.clone(),
                    what: what.clone(),
                    dir: self.root.clone(),
                });
            }
        }
        Ok(())
    }

    /// Refuses unless every cache file present was written by rankine: the recorded scene
    /// carries rankine's header, frames are rankine PLY frames, the checkpoint has its magic,
    /// stats.csv its header. `--force` deletes only such a cache.
    pub fn check_ours(&self) -> Result<(), CacheError> {
        let starts = |p: &Path, n: usize| -> Result<Option<Vec<u8>>, CacheError> {
            if !p.exists() {
                return Ok(None);
            }
            let mut head = vec![0u8; n];
            let mut f = fs::File::open(p).map_err(io_err(p))?;
            let got = std::io::Read::read(&mut f, &mut head).map_err(io_err(p))?;
            head.truncate(got);
            Ok(Some(head))
        };
        let foreign = |path: PathBuf, message: &str| {
            Err(CacheError::Foreign {
                path,
                message: message.into(),
            })
        };
        let scene = self.scene_path();
        if let Some(h) = starts(&scene, 64)? {
            if !h.starts_with(SCENE_HEADER.as_bytes()) {
                return foreign(scene, "it lacks the header of a scene recorded by rankine");
            }
        }
        let stats = self.stats_path();
        if let Some(h) = starts(&stats, 11)? {
            if !h.starts_with(b"frame,time,") {
                return foreign(stats, "it lacks the header of rankine's stats.csv");
            }
        }
        let solids = self.solids_path();
        if let Some(h) = starts(&solids, 17)? {
            if !h.starts_with(b"frame,time,solid,") {
                return foreign(solids, "it lacks the header of rankine's solids.csv");
            }
        }
        let ck = self.checkpoint_path();
        if let Some(h) = starts(&ck, 7)? {
            if h != b"RNKCKPT" {
                return foreign(ck, "it is not a rankine checkpoint");
            }
        }
        for p in self.solid_meshes()? {
            if !is_solid_mesh(&p) {
                return foreign(p, "it is not a solid mesh written by rankine");
            }
        }
        for f in self.frames()? {
            let p = self.frame_path(f);
            let head = starts(&p, 256)?.unwrap_or_default();
            let text = String::from_utf8_lossy(&head);
            if !(text.starts_with("ply") && text.contains("comment rankine format")) {
                return foreign(p, "it is not a rankine particle frame");
            }
        }
        Ok(())
    }

    /// The files a resume from frame `last` relies on that are missing or damaged, one line
    /// each with what is wrong: every frame 0..=last must read whole, and stats.csv must hold
    /// one complete row per frame 0..=last, in order.
    pub fn damaged_up_to(&self, last: u64) -> Result<Vec<String>, CacheError> {
        let mut out = Vec::new();
        for f in 0..=last {
            let p = self.frame_path(f);
            if !p.exists() {
                out.push(format!("{} (missing)", p.display()));
            } else if let Err(e) = self.read_frame(f) {
                out.push(format!("{} ({e})", p.display()));
            }
        }
        let p = self.stats_path();
        let Ok(text) = fs::read_to_string(&p) else {
            out.push(format!("{} (missing or unreadable)", p.display()));
            return Ok(out);
        };
        let mut lines = text.lines();
        let columns = lines.next().map_or(0, |h| h.split(',').count());
        let mut next = 0;
        for line in lines {
            match stats::frame_of_line(line) {
                Some(f) if f > last => break,
                Some(f) if f == next && line.split(',').count() == columns => next += 1,
                _ => break,
            }
        }
        if next <= last {
            out.push(format!(
                "{} (the row of frame {next} is missing or incomplete)",
                p.display()
            ));
        }
        Ok(out)
    }

    /// Creates the folders.
    pub fn create(&self) -> Result<(), CacheError> {
        let d = self.frames_dir();
        fs::create_dir_all(&d).map_err(io_err(&d))
    }

    /// The scene the cache was made with, if recorded, as it ran: a scene recorded under an
    /// older generation of defaults reads with the interval it ran at ([`scene_as_run`]).
    pub fn read_scene(&self) -> Result<Option<Scene>, CacheError> {
        Ok(self
            .read_scene_as_written()?
            .map(|(scene, generation)| scene_as_run(scene, generation)))
    }

    /// The recorded scene exactly as written (the scene the run's checkpoints fingerprint), and
    /// the generation of defaults it was written under (its `# defaults` header line; 1 without
    /// one).
    pub fn read_scene_as_written(&self) -> Result<Option<(Scene, u32)>, CacheError> {
        let p = self.scene_path();
        if !p.exists() {
            return Ok(None);
        }
        let scene = crate::scene::load(&p).map_err(|e| CacheError::Corrupt {
            path: p.clone(),
            message: format!("cannot read the recorded scene: {e}"),
            fix: "run with --force to start over".into(),
        })?;
        let text = fs::read_to_string(&p).map_err(io_err(&p))?;
        let generation = text
            .lines()
            .take_while(|l| l.starts_with('#'))
            .find_map(|l| l.strip_prefix(DEFAULTS_HEADER)?.trim().parse::<u32>().ok())
            .unwrap_or(1);
        Ok(Some((scene, generation)))
    }

    /// Writes `DIR/scene.toml`, with a fingerprint of every asset file the scene reads in its
    /// header comments (`# asset PATH FINGERPRINT`), so that a resume can tell whether a mesh
    /// or level set changed in between.
    pub fn write_scene(&self, scene: &Scene) -> Result<(), CacheError> {
        let p = self.scene_path();
        let mut text = format!(
            "{SCENE_HEADER} {} (every default written out).\n{DEFAULTS_HEADER} {DEFAULTS_GENERATION}\n",
            env!("CARGO_PKG_VERSION")
        );
        for (label, fingerprint) in asset_fingerprints(scene) {
            text.push_str(&format!("# asset {label} {fingerprint}\n"));
        }
        text.push_str(&scene.to_toml());
        atomic::write_bytes(&p, text.as_bytes()).map_err(io_err(&p))
    }

    /// The asset fingerprints recorded in `DIR/scene.toml` (empty when there is none).
    pub fn read_asset_fingerprints(&self) -> Result<Vec<(String, String)>, CacheError> {
        let p = self.scene_path();
        if !p.exists() {
            return Ok(Vec::new());
        }
        let text = fs::read_to_string(&p).map_err(io_err(&p))?;
        Ok(text
            .lines()
            .filter_map(|l| l.strip_prefix("# asset "))
            .filter_map(|l| {
                let (label, fp) = l.rsplit_once(' ')?;
                Some((label.to_string(), fp.to_string()))
            })
            .collect())
    }

    /// Writes one frame's point cloud.
    pub fn write_frame(
        &self,
        frame: u64,
        time: f64,
        scene: &Scene,
        f: &FrameFields<'_>,
    ) -> Result<(), CacheError> {
        let particles = (0..f.x.len()).map(|i| {
            let (x, v, w) = (f.x[i], f.v[i], f.omega[i]);
            ParticleVertex(
                [
                    x.x as f32,
                    x.y as f32,
                    x.z as f32,
                    v.x as f32,
                    v.y as f32,
                    v.z as f32,
                    f.rho[i] as f32,
                    f.p[i] as f32,
                    w.x as f32,
                    w.y as f32,
                    w.z as f32,
                ],
                f.id[i],
            )
        });
        let comments = vec![
            "rankine format 2".to_string(),
            format!("rankine frame {frame}"),
            format!("rankine time {time:.9}"),
            format!("rankine particle_radius {}", scene.particle_radius),
            format!("rankine rest_density {}", scene.rest_density),
            format!("rankine fps {}", scene.output.fps),
            format!(
                "rankine domain {} {} {} {} {} {}",
                f.domain.0[0],
                f.domain.0[1],
                f.domain.0[2],
                f.domain.1[0],
                f.domain.1[1],
                f.domain.1[2]
            ),
        ];
        let p = self.frame_path(frame);
        let n = f.x.len();
        atomic::write(&p, |w| {
            ply::write_particle_stream(w, &comments, n, particles, true)
        })
        .map_err(io_err(&p))
    }

    /// Reads one frame, with an error naming the file when it is truncated or corrupt.
    pub fn read_frame(&self, frame: u64) -> Result<PointCloud, CacheError> {
        read_point_cloud(&self.frame_path(frame))
    }

    /// Rewrites `stats.csv` with `lines` (data lines, without the header).
    pub fn write_stats(&self, lines: &[String]) -> Result<(), CacheError> {
        write_table(&self.stats_path(), stats::HEADER, lines)
    }

    /// Data lines of `stats.csv` for frames `<= last` (empty when the file is absent). Rows an
    /// older rankine wrote, under a header that [`stats::HEADER`] extends, get empty fields for
    /// the columns it did not measure, so that a resumed cache holds rows of one width. Rows
    /// under any other header (a newer rankine's, or a damaged one) are refused: rewritten
    /// under this header, their fields would sit under the wrong columns.
    pub fn read_stats(&self, last: u64) -> Result<Vec<String>, CacheError> {
        let path = self.stats_path();
        let (on_disk, lines) = read_table(&path, last)?;
        if on_disk == stats::HEADER || lines.is_empty() {
            return Ok(lines);
        }
        if !stats::HEADER.starts_with(&format!("{on_disk},")) {
            return Err(CacheError::Corrupt {
                path,
                message: format!(
                    "has the columns `{on_disk}`, which are neither this rankine's nor the first columns of them (an older rankine's), so its rows cannot be continued"
                ),
                fix: "resume with the rankine that wrote this cache, or run with --force to start over (it replaces the frames and stats.csv)".into(),
            });
        }
        let missing = stats::HEADER.split(',').count() - on_disk.split(',').count();
        let pad = ",".repeat(missing);
        Ok(lines.into_iter().map(|l| l + &pad).collect())
    }

    /// `DIR/solids.csv`: the pose of every moving solid at every frame (see
    /// [`stats::SOLIDS_HEADER`]); written only for scenes with moving solids.
    pub fn solids_path(&self) -> PathBuf {
        self.root.join("solids.csv")
    }

    /// Rewrites `solids.csv` with `lines`.
    pub fn write_solids(&self, lines: &[String]) -> Result<(), CacheError> {
        write_table(&self.solids_path(), stats::SOLIDS_HEADER, lines)
    }

    /// `DIR/solids/`: the render mesh of every solid in its rest placement,
    /// `NN_NAME.obj` with NN the index of its `[[boundary]]` entry (the `solid` column of
    /// `solids.csv`); see [`SOLID_MESH_HEADER`].
    pub fn solid_meshes_dir(&self) -> PathBuf {
        self.root.join("solids")
    }

    /// The solid render meshes in `solids/`, sorted by file name.
    pub fn solid_meshes(&self) -> Result<Vec<PathBuf>, CacheError> {
        let dir = self.solid_meshes_dir();
        if !dir.is_dir() {
            return Ok(Vec::new());
        }
        let mut out = Vec::new();
        for e in fs::read_dir(&dir).map_err(io_err(&dir))? {
            let p = e.map_err(io_err(&dir))?.path();
            if p.extension().is_some_and(|x| x == "obj") {
                out.push(p);
            }
        }
        out.sort();
        Ok(out)
    }

    /// Writes the solids' render meshes `(file name, mesh)` into `solids/` (each atomically,
    /// only when its bytes change) and deletes the ones of ours no longer in the list.
    pub fn write_solid_meshes(
        &self,
        meshes: &[(String, crate::primitives::tri_mesh::TriMesh)],
    ) -> Result<(), CacheError> {
        let dir = self.solid_meshes_dir();
        if meshes.is_empty() && !dir.exists() {
            return Ok(());
        }
        fs::create_dir_all(&dir).map_err(io_err(&dir))?;
        for (name, mesh) in meshes {
            let path = dir.join(name);
            let mut bytes = Vec::new();
            let comments = [SOLID_MESH_HEADER.to_string()];
            crate::io::obj::write_tri_mesh(&mut bytes, &comments, mesh).map_err(io_err(&path))?;
            let done = atomic::write_if_changed(&path, &bytes, is_solid_mesh);
            if done.map_err(io_err(&path))? == atomic::Replaced::Foreign {
                return Err(CacheError::Foreign {
                    path,
                    message: "it is not a solid mesh written by rankine".into(),
                });
            }
        }
        for p in self.solid_meshes()? {
            let listed = meshes
                .iter()
                .any(|(n, _)| p.file_name() == Some(n.as_ref()));
            if !listed && is_solid_mesh(&p) {
                fs::remove_file(&p).map_err(io_err(&p))?;
            }
        }
        Ok(())
    }

    /// Data lines of `solids.csv` for frames `<= last`.
    pub fn read_solids(&self, last: u64) -> Result<Vec<String>, CacheError> {
        Ok(read_table(&self.solids_path(), last)?.1)
    }

    /// Writes the checkpoint of `state` after output frame `frame` of the scene with fingerprint
    /// `scene`, streamed to the file ([`checkpoint::write()`]).
    pub fn write_checkpoint(
        &self,
        scene: Option<u32>,
        frame: u64,
        state: &WorldState,
    ) -> Result<(), CacheError> {
        let p = self.checkpoint_path();
        atomic::write(&p, |w| checkpoint::write(scene, frame, state, w)).map_err(io_err(&p))
    }

    /// Reads the checkpoint, if there is one.
    pub fn read_checkpoint(&self) -> Result<Option<Checkpoint>, CacheError> {
        let p = self.checkpoint_path();
        if !p.exists() {
            return Ok(None);
        }
        let bytes = fs::read(&p).map_err(io_err(&p))?;
        Checkpoint::decode(&bytes)
            .map(Some)
            .map_err(|e| CacheError::Corrupt {
                path: p.clone(),
                message: e.to_string(),
                fix: "run with --force to start over (the frames on disk stay valid for meshing)"
                    .into(),
            })
    }
}

/// Reads a particle point cloud, by extension: legacy VTK (`.vtk`), Houdini BGEO (`.bgeo`,
/// `.bgeo.gz`) or PLY (anything else), naming the file in errors.
pub fn read_point_cloud(path: &Path) -> Result<PointCloud, CacheError> {
    let file = fs::File::open(path).map_err(io_err(path))?;
    let name = path
        .file_name()
        .unwrap_or_default()
        .to_string_lossy()
        .to_lowercase();
    let (read, kind, fix) = if name.ends_with(".vtk") {
        (
            crate::io::vtk::read_particles(BufReader::new(file)),
            "legacy VTK",
            "re-export it from the program that wrote it",
        )
    } else if name.ends_with(".bgeo") || name.ends_with(".bgeo.gz") {
        (
            crate::io::bgeo::read_particles(BufReader::new(file)),
            "BGEO (version 5)",
            "re-export it from the program that wrote it",
        )
    } else {
        (
            ply::read_particles(BufReader::new(file)),
            "PLY",
            "the file may be truncated: re-create it (rankine simulate --resume rewrites missing frames after the checkpoint; otherwise --force)",
        )
    };
    read.map_err(|e| CacheError::Corrupt {
        path: path.to_path_buf(),
        message: format!("not a readable {kind} point cloud ({e})"),
        fix: fix.into(),
    })
}

/// Fingerprint `crc32:HEX,bytes:N` of every asset file of `scene` that can be read (one that
/// cannot is reported by the simulation itself).
pub fn asset_fingerprints(scene: &Scene) -> Vec<(String, String)> {
    scene
        .asset_paths()
        .into_iter()
        .filter_map(|(label, path)| {
            let bytes = fs::read(&path).ok()?;
            Some((
                label,
                format!(
                    "crc32:{:08x},bytes:{}",
                    crc32fast::hash(&bytes),
                    bytes.len()
                ),
            ))
        })
        .collect()
}

/// Writes a CSV table atomically: `header`, then `lines`.
fn write_table(p: &Path, header: &str, lines: &[String]) -> Result<(), CacheError> {
    let mut text = String::with_capacity(64 + lines.len() * 160);
    text.push_str(header);
    text.push('\n');
    for l in lines {
        text.push_str(l);
        text.push('\n');
    }
    atomic::write_bytes(p, text.as_bytes()).map_err(io_err(p))
}

/// The header line and the data lines of a CSV table whose first column is the frame, for
/// frames `<= last` (both empty when the file is absent).
fn read_table(p: &Path, last: u64) -> Result<(String, Vec<String>), CacheError> {
    if !p.exists() {
        return Ok((String::new(), Vec::new()));
    }
    let text = fs::read_to_string(p).map_err(io_err(p))?;
    let mut lines = text.lines();
    let header = lines.next().unwrap_or_default().to_owned();
    let rows = lines
        .filter(|l| stats::frame_of_line(l).is_some_and(|f| f <= last))
        .map(str::to_owned)
        .collect();
    Ok((header, rows))
}
