//! Reading triangle meshes from Wavefront OBJ files with tobj.

use crate::primitives::tri_mesh::TriMesh;
use glam::DVec3;
use std::path::Path;

/// Loads every object of the OBJ file at `path` into one triangle mesh (m). Polygons are
/// triangulated as fans; points and lines are ignored. Errors name the file and the cause.
pub fn load(path: &Path) -> Result<TriMesh, String> {
    if !path.is_file() {
        return Err(format!(
            "{}: no such file. Fix: check the path (relative paths start at the scene file's folder)",
            path.display()
        ));
    }
    let options = tobj::LoadOptions {
        triangulate: true,
        single_index: true,
        ignore_points: true,
        ignore_lines: true,
    };
    let (models, _materials) = tobj::load_obj(path, &options).map_err(|e| {
        format!(
            "{}: not a readable OBJ file ({e}). Fix: export it again as Wavefront OBJ (Blender: File > Export > Wavefront (.obj))",
            path.display()
        )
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
        return Err(format!(
            "{}: a vertex has a non-finite coordinate {v:?}. Fix: repair the mesh and export again",
            path.display()
        ));
    }
    Ok(mesh)
}
