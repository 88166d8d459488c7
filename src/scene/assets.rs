//! The files a scene reads (OBJ meshes, VDB level sets), loaded into plain triangle meshes before
//! the simulation is built, so that `sim` receives geometry and never opens a file.

use super::{Boundary, FluidBlock, Scene};
use crate::primitives::tri_mesh::TriMesh;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::Arc;

/// The loaded meshes of a scene, by scene entry (`fluid[0]`, `boundary[2]`).
#[derive(Clone, Debug, Default)]
pub struct Assets {
    meshes: BTreeMap<String, Loaded>,
}

/// One loaded file.
#[derive(Clone, Debug)]
pub struct Loaded {
    /// The file, resolved against the scene's folder.
    pub path: PathBuf,
    /// Its triangles (m, before the entry's transform).
    pub mesh: Arc<TriMesh>,
}

/// A scene file could not be loaded.
#[derive(Debug, thiserror::Error)]
#[error("{entry}: {cause}")]
pub struct AssetError {
    /// Scene entry, e.g. `boundary[2]`.
    pub entry: String,
    /// Why, naming the file and the fix.
    #[source]
    pub cause: LoadError,
}

/// Why a mesh or VDB file could not be loaded.
#[derive(Debug, thiserror::Error)]
pub enum LoadError {
    /// An OBJ mesh.
    #[error(transparent)]
    Obj(#[from] crate::io::obj_load::ObjError),
    /// A VDB level set.
    #[error(transparent)]
    Vdb(#[from] crate::io::vdb::VdbError),
}

impl Assets {
    /// Reads every mesh and VDB file of `scene`, relative to `scene.base_dir`.
    pub fn load(scene: &Scene) -> Result<Self, AssetError> {
        let mut meshes = BTreeMap::new();
        let mut add = |entry: String, path: PathBuf, mesh: Result<TriMesh, LoadError>| {
            let mesh = mesh.map_err(|cause| AssetError {
                entry: entry.clone(),
                cause,
            })?;
            meshes.insert(
                entry,
                Loaded {
                    path,
                    mesh: Arc::new(mesh),
                },
            );
            Ok(())
        };
        for (i, f) in scene.fluid.iter().enumerate() {
            if let FluidBlock::Mesh(m) = f {
                let path = asset_path(&scene.base_dir, &m.path);
                let mesh = crate::io::obj_load::load(&path).map_err(LoadError::from);
                add(format!("fluid[{i}]"), path, mesh)?;
            }
        }
        for (i, b) in scene.boundary.iter().enumerate() {
            let (path, mesh) = match b {
                Boundary::Mesh(m) => {
                    let path = asset_path(&scene.base_dir, &m.path);
                    let mesh = crate::io::obj_load::load(&path).map_err(LoadError::from);
                    (path, mesh)
                }
                Boundary::Vdb(v) => {
                    let path = asset_path(&scene.base_dir, &v.path);
                    let mesh = crate::io::vdb::load_level_set(&path, v.grid.as_deref())
                        .map_err(LoadError::from);
                    (path, mesh)
                }
                _ => continue,
            };
            add(format!("boundary[{i}]"), path, mesh)?;
        }
        Ok(Self { meshes })
    }

    /// The loaded file of scene entry `entry` (`fluid[i]` or `boundary[i]`).
    pub fn get(&self, entry: &str) -> Option<&Loaded> {
        self.meshes.get(entry)
    }
}

/// Resolves an asset path of the scene against the scene file's folder.
pub fn asset_path(base: &Path, path: &str) -> PathBuf {
    let p = Path::new(path);
    if p.is_absolute() {
        p.to_path_buf()
    } else {
        base.join(p)
    }
}
