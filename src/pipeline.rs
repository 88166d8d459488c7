//! Shot pipelines (`pipelines/*.toml`): a scene, an output folder and mesh settings, run as
//! simulate -> mesh by `rankine run`. Output layout: `OUTPUT/cache/` (the frame cache) and
//! `OUTPUT/meshes/fluid_NNNN.ply|obj`. Re-running a pipeline resumes both stages.

use crate::meshing::Format;
use crate::surface::SurfaceParams;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// The built-in default pipeline (`pipelines/default.toml`).
pub const DEFAULT_PIPELINE: &str = include_str!("../pipelines/default.toml");
/// The scene of the built-in default pipeline (`scenes/default_shot.toml`).
pub const DEFAULT_SCENE: &str = include_str!("../scenes/default_shot.toml");

/// A pipeline file.
#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Pipeline {
    /// Scene file, relative to the pipeline file.
    pub scene: PathBuf,
    /// Output folder, relative to the working directory.
    pub output: PathBuf,
    /// Mesh settings.
    #[serde(default)]
    pub mesh: MeshOptions,
}

/// Surface-stage settings of a pipeline (lengths in particle radii).
#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct MeshOptions {
    /// `ply` or `obj`. Default ply.
    pub format: Format,
    /// `anisotropic` or `isotropic`. Default anisotropic.
    pub kernel: KernelShape,
    /// Smoothing length (r). Default 2.
    pub smoothing_length: f64,
    /// Cube size (r). Default 0.5.
    pub cube_size: f64,
    /// Iso value; unset = calibrated.
    pub iso: Option<f64>,
    /// Vertex normals. Default true.
    pub normals: bool,
    /// Taubin smoothing iterations. Default 0.
    pub smoothing_iterations: usize,
    /// Drop components with fewer triangles. Default 0.
    pub min_component_triangles: usize,
    /// Vertex attributes on PLY meshes: velocity_x/y/z and speed (m/s), vorticity (1/s),
    /// interpolated from the particles. Default true.
    pub attributes: bool,
}

/// Kernel choice.
#[derive(Clone, Copy, Debug, Deserialize, Serialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum KernelShape {
    /// Yu & Turk 2013 anisotropic kernels.
    Anisotropic,
    /// Isotropic spheres.
    Isotropic,
}

impl Default for MeshOptions {
    fn default() -> Self {
        let d = SurfaceParams::default();
        Self {
            format: Format::Ply,
            kernel: KernelShape::Anisotropic,
            smoothing_length: d.smoothing_length,
            cube_size: d.cube_size,
            iso: None,
            normals: true,
            smoothing_iterations: 0,
            min_component_triangles: 0,
            attributes: d.attributes,
        }
    }
}

impl MeshOptions {
    /// Surface parameters for particle radius `r` (m; <= 0 = from the cache).
    pub fn params(&self, r: f64) -> SurfaceParams {
        SurfaceParams {
            particle_radius: r,
            smoothing_length: self.smoothing_length,
            cube_size: self.cube_size,
            iso: self.iso,
            anisotropic: self.kernel == KernelShape::Anisotropic,
            normals: self.normals,
            smoothing_iterations: self.smoothing_iterations,
            min_component_triangles: self.min_component_triangles,
            attributes: self.attributes,
            ..SurfaceParams::default()
        }
    }
}

/// A pipeline could not be read.
#[derive(Debug, thiserror::Error)]
#[error("{}: {message}\n  fix: {fix}", path.display())]
pub struct PipelineError {
    /// Pipeline file.
    pub path: PathBuf,
    /// What is wrong.
    pub message: String,
    /// How to fix it.
    pub fix: String,
}

impl Pipeline {
    /// Parses pipeline text (`path` for messages).
    pub fn parse(text: &str, path: &Path) -> Result<Self, PipelineError> {
        let pipe: Self = toml::from_str(text).map_err(|e| {
            let line = e
                .span()
                .map(|s| text[..s.start.min(text.len())].matches('\n').count() + 1)
                .unwrap_or(0);
            PipelineError {
                path: path.to_path_buf(),
                message: format!("line {line}: {}", e.message()),
                fix: "see pipelines/default.toml for the fields".into(),
            }
        })?;
        pipe.check(path)?;
        Ok(pipe)
    }

    /// Checks every stage's settings before any stage runs, naming the pipeline field (the
    /// `[mesh]` lengths are in particle radii, so they are checked at r = 1).
    fn check(&self, path: &Path) -> Result<(), PipelineError> {
        self.mesh
            .params(1.0)
            .validate()
            .map_err(|(what, message)| PipelineError {
                path: path.to_path_buf(),
                message: format!("field `mesh.{}`: {message}", what.replace('-', "_")),
                fix: "see pipelines/default.toml for the [mesh] fields and their ranges".into(),
            })
    }

    /// Reads a pipeline file.
    pub fn load(path: &Path) -> Result<Self, PipelineError> {
        let text = std::fs::read_to_string(path).map_err(|e| PipelineError {
            path: path.to_path_buf(),
            message: format!("cannot read the pipeline file ({e})"),
            fix: "check the path".into(),
        })?;
        Self::parse(&text, path)
    }
}
