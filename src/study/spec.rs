//! The study file: a base scene, the variants that change it, the charts to draw.
//!
//! ```toml
//! name = "energy"                       # default: the file name
//! scene = "../../scenes/blocks_fall.toml"  # base scene, relative to this file
//! output = "out/studies/energy"         # default out/studies/<name>, relative to the cwd
//! end_time = 3.0                        # s; overrides the scene's output.end_time
//! resolution = 1.0                      # divides the scene's particle radius
//! charts = ["energy", "energy_split"]   # energy | energy_split | sweep | speed_accuracy | wake | vorticity_cost
//!
//! [[variant]]
//! name = "rankine_b06"                  # folder name under variants/ and legend entry
//! label = "Rankine, beta 0.6"           # optional legend text
//! set = { "turbulence.model" = "rankine", "turbulence.beta" = 0.6 }  # dotted scene keys
//! resolution = 2.0                      # optional, overrides the study's
//! ```
//!
//! Optional measurements: `[front]` (the dam-break front against Martin & Moyce 1952) and
//! `[wake]` (vorticity in a box behind an obstacle), both read from the cached frames.

use crate::scene::{self, Scene, SceneError};
use serde::Deserialize;
use std::path::{Path, PathBuf};

/// A parsed study file.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Study {
    /// Study name (default: the file name without extension).
    #[serde(default)]
    pub name: String,
    /// Base scene file, relative to the study file.
    pub scene: PathBuf,
    /// Output folder, relative to the working directory (default `out/studies/<name>`).
    #[serde(default)]
    pub output: Option<PathBuf>,
    /// Simulated time of every variant (s); default: the scene's `output.end_time`.
    #[serde(default)]
    pub end_time: Option<f64>,
    /// Resolution factor of every variant (divides the particle radius). Default 1.
    #[serde(default = "one")]
    pub resolution: f64,
    /// Charts to draw.
    #[serde(default)]
    pub charts: Vec<ChartKind>,
    /// Dam-break front measurement.
    #[serde(default)]
    pub front: Option<Front>,
    /// Wake vorticity measurement.
    #[serde(default)]
    pub wake: Option<Region>,
    /// SPlisHSPlasH points on the speed-accuracy chart, when `pysplishsplash` is importable
    /// (see `pipelines/studies/peers/`). Default: none.
    #[serde(default)]
    pub peer: Option<Peer>,
    /// The exact answer of the vorticity-cost chart, where the flow has one: drawn as a level
    /// line; a variant that retains more than it is named in the title and kept off the Pareto
    /// front. Default: none.
    #[serde(default)]
    pub reference: Option<Reference>,
    /// The variants, run in order.
    #[serde(rename = "variant", default)]
    pub variants: Vec<Variant>,
    /// Folder of the study file (set by [`load`]).
    #[serde(skip)]
    pub base_dir: PathBuf,
}

/// An exact value of what the vorticity-cost chart measures (the kinetic energy at the end over
/// the start, or the mean wake vorticity in 1/s).
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Reference {
    /// The value.
    pub value: f64,
    /// Legend text, e.g. "analytic viscous decay".
    pub label: String,
}

/// One variant of the base scene.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Variant {
    /// Folder name and default legend text: letters, digits, `_`, `-`, `.`.
    pub name: String,
    /// Legend text.
    #[serde(default)]
    pub label: Option<String>,
    /// Scene keys to set, dotted (`"turbulence.beta" = 0.6`).
    #[serde(default)]
    pub set: toml::Table,
    /// Resolution factor (overrides the study's).
    #[serde(default)]
    pub resolution: Option<f64>,
}

/// Charts a study can draw.
#[derive(Clone, Copy, Debug, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum ChartKind {
    /// Total and kinetic energy over time (paper Fig. 11).
    Energy,
    /// Linear against rotational kinetic energy over time (paper Fig. 12).
    EnergySplit,
    /// Kinetic energy and vorticity over time across a parameter sweep (paper Fig. 7).
    Sweep,
    /// Wall time per simulated second against density and front error, Pareto front marked.
    SpeedAccuracy,
    /// Vorticity in the wake region over time (paper Fig. 4).
    Wake,
    /// What each variant retained against its wall time per simulated second, one point per
    /// variant: the mean wake vorticity with `[wake]`, otherwise the kinetic energy at the end
    /// over the start. Does a turbulence model beat simply refining the resolution?
    VorticityCost,
}

/// The dam-break front: the largest coordinate of the fluid along `axis` (plus a particle
/// radius), measured from `origin`, in units of the column width, against Martin & Moyce
/// (1952, a = 2.25 in) for T = t sqrt(2 g / width) <= 3.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Front {
    /// Initial column width a (m).
    pub width: f64,
    /// Coordinate of the wall behind the column (m). Default 0.
    #[serde(default)]
    pub origin: f64,
    /// Axis the front runs along: 0 = x, 1 = y, 2 = z. Default 0.
    #[serde(default)]
    pub axis: usize,
}

/// An axis-aligned box (m).
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Region {
    /// Minimum corner (m).
    pub min: [f64; 3],
    /// Maximum corner (m).
    pub max: [f64; 3],
}

/// Peer runs for the speed-accuracy chart.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Peer {
    /// SPlisHSPlasH methods to run (`"iisph"`, `"dfsph"`).
    pub methods: Vec<String>,
    /// Tolerances (fractions of rho0) to run each method at.
    pub tolerances: Vec<f64>,
    /// Python interpreter with `pysplishsplash` (default `target/peers/venv/bin/python`, or
    /// `RANKINE_PEER_PYTHON`). The peer points are left out when it is missing.
    #[serde(default)]
    pub python: Option<PathBuf>,
}

fn one() -> f64 {
    1.0
}

/// The study file cannot be used.
#[derive(Debug, thiserror::Error)]
pub enum StudyError {
    /// The file cannot be read.
    #[error("{}: {source}", path.display())]
    Io {
        /// Study file.
        path: PathBuf,
        /// Cause.
        source: std::io::Error,
    },
    /// The file is not a valid study.
    #[error("{}: {message}\n    fix: {fix}", path.display())]
    Invalid {
        /// Study file.
        path: PathBuf,
        /// What is wrong.
        message: String,
        /// How to fix it.
        fix: String,
    },
    /// A variant's scene is invalid.
    #[error("{}: variant `{variant}`: {source}", path.display())]
    Scene {
        /// Study file.
        path: PathBuf,
        /// Variant name.
        variant: String,
        /// Cause (boxed: a scene error carries every problem found).
        source: Box<SceneError>,
    },
}

/// Reads and checks the study file at `path`.
pub fn load(path: &Path) -> Result<Study, StudyError> {
    let text = std::fs::read_to_string(path).map_err(|source| StudyError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    let invalid = |message: String, fix: &str| StudyError::Invalid {
        path: path.to_path_buf(),
        message,
        fix: fix.to_string(),
    };
    let mut study: Study = toml::from_str(&text)
        .map_err(|e| invalid(e.to_string(), "see docs/study.md for the study format"))?;
    study.base_dir = path
        .parent()
        .filter(|p| !p.as_os_str().is_empty())
        .unwrap_or(Path::new("."))
        .to_path_buf();
    if study.name.is_empty() {
        // Derived from the file name: unsafe characters become `_`.
        study.name = path
            .file_stem()
            .map(|s| {
                s.to_string_lossy()
                    .chars()
                    .map(|c| if folder_char(c) { c } else { '_' })
                    .collect()
            })
            .unwrap_or_else(|| "study".into());
    } else if !is_folder_name(&study.name) {
        return Err(invalid(
            format!(
                "study name `{}` is not a folder name",
                study.name.escape_debug()
            ),
            "use letters, digits, `_`, `-` and `.` only (it names folders and farm jobs)",
        ));
    }
    if let Some(r) = &study.reference {
        if !r.value.is_finite() {
            return Err(invalid(
                format!("reference.value = {} is not a number", r.value),
                "give the exact answer as a finite number",
            ));
        }
    }
    if study.variants.is_empty() {
        return Err(invalid(
            "the study has no [[variant]]".into(),
            "add at least one [[variant]] with a name",
        ));
    }
    let mut seen = std::collections::HashSet::new();
    for v in &study.variants {
        if !is_folder_name(&v.name) {
            return Err(invalid(
                format!(
                    "variant name `{}` is not a folder name",
                    v.name.escape_debug()
                ),
                "use letters, digits, `_`, `-` and `.` only",
            ));
        }
        if !seen.insert(v.name.clone()) {
            return Err(invalid(
                format!("two variants are named `{}`", v.name),
                "give every [[variant]] its own name",
            ));
        }
        for r in v
            .resolution
            .iter()
            .chain(std::iter::once(&study.resolution))
        {
            if !(r.is_finite() && *r > 0.0 && *r <= 16.0) {
                return Err(invalid(
                    format!("resolution {r} of variant `{}` is outside (0, 16]", v.name),
                    "use 1 for the scene's own size, 2 for twice as fine",
                ));
            }
        }
    }
    if let Some(t) = study.end_time {
        if !(t.is_finite() && t > 0.0) {
            return Err(invalid(
                format!("end_time = {t}"),
                "give a positive number of seconds",
            ));
        }
    }
    if let Some(f) = &study.front {
        if !(f.width.is_finite() && f.width > 0.0 && f.axis < 3) {
            return Err(invalid(
                "front needs a positive width (m) and axis 0, 1 or 2".into(),
                "e.g. [front] width = 0.1, origin = 0.0, axis = 0",
            ));
        }
    }
    if study.charts.contains(&ChartKind::Wake) && study.wake.is_none() {
        return Err(invalid(
            "charts lists \"wake\" but there is no [wake] region".into(),
            "add [wake] min = [x, y, z] and max = [x, y, z] (m) behind the obstacle",
        ));
    }
    Ok(study)
}

impl Study {
    /// The base scene file.
    pub fn scene_path(&self) -> PathBuf {
        self.base_dir.join(&self.scene)
    }

    /// The output folder.
    pub fn output_dir(&self) -> PathBuf {
        self.output
            .clone()
            .unwrap_or_else(|| Path::new("out/studies").join(&self.name))
    }

    /// The scene of variant `v`: the base scene with the variant's keys set, the study's end
    /// time and the resolution applied, validated. `study_path` is used in messages.
    pub fn variant_scene(&self, v: &Variant, study_path: &Path) -> Result<Scene, StudyError> {
        let scene_path = self.scene_path();
        let err = |source| StudyError::Scene {
            path: study_path.to_path_buf(),
            variant: v.name.clone(),
            source: Box::new(source),
        };
        let text = std::fs::read_to_string(&scene_path).map_err(|source| {
            err(SceneError::Io {
                path: scene_path.clone(),
                source,
            })
        })?;
        let mut table: toml::Table = toml::from_str(&text).map_err(|_| {
            // Let the scene parser produce its message with line and column.
            match scene::parse(&text, &scene_path) {
                Err(e) => err(e),
                Ok(_) => StudyError::Invalid {
                    path: scene_path.clone(),
                    message: "not a TOML table".into(),
                    fix: "check the scene file".into(),
                },
            }
        })?;
        for (key, value) in &v.set {
            set_dotted(&mut table, key, value.clone()).map_err(|message| StudyError::Invalid {
                path: study_path.to_path_buf(),
                message: format!("variant `{}`: set `{key}`: {message}", v.name),
                fix: "use dotted scene keys such as \"turbulence.beta\" or \"solver.kind\"".into(),
            })?;
        }
        if let Some(t) = self.end_time {
            let output = table
                .entry("output")
                .or_insert_with(|| toml::Value::Table(Default::default()));
            if let Some(o) = output.as_table_mut() {
                o.insert("end_time".into(), toml::Value::Float(t));
            }
        }
        let label = format!("{} (variant {})", scene_path.display(), v.name);
        let merged = toml::to_string(&table).expect("a TOML table serialises");
        let mut scene = scene::parse(&merged, Path::new(&label)).map_err(err)?;
        scene.base_dir = scene_path
            .parent()
            .filter(|p| !p.as_os_str().is_empty())
            .unwrap_or(Path::new("."))
            .to_path_buf();
        if scene.name.is_empty() {
            scene.name = v.name.clone();
        }
        let resolution = v.resolution.unwrap_or(self.resolution);
        if resolution != 1.0 {
            scene = scene.with_resolution(resolution);
            scene::revalidate(&scene, Path::new(&label)).map_err(err)?;
        }
        Ok(scene)
    }
}

impl Variant {
    /// Legend text.
    pub fn label(&self) -> &str {
        self.label.as_deref().unwrap_or(&self.name)
    }
}

/// Sets `a.b.c = value` in `table`, creating the tables on the way.
fn set_dotted(table: &mut toml::Table, key: &str, value: toml::Value) -> Result<(), String> {
    let parts: Vec<&str> = key.split('.').collect();
    if parts.iter().any(|p| p.is_empty()) {
        return Err("empty key part".into());
    }
    let (last, path) = parts.split_last().expect("non-empty");
    let mut t = table;
    for p in path {
        let entry = t
            .entry(p.to_string())
            .or_insert_with(|| toml::Value::Table(Default::default()));
        t = entry
            .as_table_mut()
            .ok_or_else(|| format!("`{p}` is not a table in the scene"))?;
    }
    t.insert(last.to_string(), value);
    Ok(())
}

/// A character of a study or variant name: letters, digits, `_`, `-`, `.`.
fn folder_char(c: char) -> bool {
    c.is_ascii_alphanumeric() || "_-.".contains(c)
}

/// A safe folder and job name: non-empty, [`folder_char`]s only, not hidden.
fn is_folder_name(s: &str) -> bool {
    !s.is_empty() && s.chars().all(folder_char) && !s.starts_with('.')
}
