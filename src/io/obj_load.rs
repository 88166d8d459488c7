//! Reading triangle meshes from Wavefront OBJ files with tobj.

use crate::primitives::tri_mesh::TriMesh;
use glam::DVec3;
use std::path::{Path, PathBuf};

/// An OBJ file could not be loaded. Every message names the file and the fix.
#[derive(Debug, thiserror::Error)]
pub enum ObjError {
    /// No file at the path.
    #[error("{}: no such file. Fix: check the path (relative paths start at the scene file's folder)", path.display())]
    Missing {
        /// The file.
        path: PathBuf,
    },
    /// tobj could not parse it.
    #[error("{}: not a readable OBJ file ({source}). Fix: export it again as Wavefront OBJ (Blender: File > Export > Wavefront (.obj))", path.display())]
    Unreadable {
        /// The file.
        path: PathBuf,
        /// tobj's error.
        #[source]
        source: tobj::LoadError,
    },
    /// A vertex is NaN or infinite.
    #[error("{}: a vertex has a non-finite coordinate {vertex:?}. Fix: repair the mesh and export again", path.display())]
    NonFinite {
        /// The file.
        path: PathBuf,
        /// The vertex (m).
        vertex: [f64; 3],
    },
}

/// Loads every object of the OBJ file at `path` into one triangle mesh (m). Polygons are
/// triangulated as fans; points and lines are ignored.
pub fn load(path: &Path) -> Result<TriMesh, ObjError> {
    if !path.is_file() {
        return Err(ObjError::Missing {
            path: path.to_path_buf(),
        });
    }
    let options = tobj::LoadOptions {
        triangulate: true,
        single_index: true,
        ignore_points: true,
        ignore_lines: true,
    };
    let (models, _materials) =
        tobj::load_obj(path, &options).map_err(|source| ObjError::Unreadable {
            path: path.to_path_buf(),
            source,
        })?;
    let mut mesh = TriMesh::default();
    for m in &models {
        let base = mesh.vertices.len() as u32;
        let p = &m.mesh.positions;
        mesh.vertices.extend(
            p.chunks_exact(3)
                .map(|c| DVec3::new(c[0] as f64, c[1] as f64, c[2] as f64)),
        );
        mesh.triangles.extend(
            m.mesh
                .indices
                .chunks_exact(3)
                .map(|t| [base + t[0], base + t[1], base + t[2]]),
        );
    }
    if let Some(v) = mesh.vertices.iter().find(|v| !v.is_finite()) {
        return Err(ObjError::NonFinite {
            path: path.to_path_buf(),
            vertex: v.to_array(),
        });
    }
    Ok(mesh)
}
