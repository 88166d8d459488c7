//! Wavefront OBJ writer (tobj only reads): `v x y z`, `vn nx ny nz`, `f a//a b//b c//c`, 1-based,
//! with `# rankine key value` comment lines first. Written by hand because no maintained crate
//! writes OBJ; the format is three line types. Numbers use Rust's shortest round-trip formatting,
//! so a reader gets the exact f32 values back.

use crate::surface::mesh::SurfaceMesh;
use std::io::Write;

/// Writes `mesh` as OBJ with the given comment lines.
pub fn write_mesh<W: Write>(
    out: &mut W,
    comments: &[String],
    mesh: &SurfaceMesh,
) -> std::io::Result<()> {
    for c in comments {
        writeln!(out, "# {c}")?;
    }
    for v in &mesh.vertices {
        writeln!(out, "v {} {} {}", v[0], v[1], v[2])?;
    }
    for n in &mesh.normals {
        writeln!(out, "vn {} {} {}", n[0], n[1], n[2])?;
    }
    let with_normals = !mesh.normals.is_empty();
    for t in &mesh.triangles {
        let (a, b, c) = (t[0] + 1, t[1] + 1, t[2] + 1);
        if with_normals {
            writeln!(out, "f {a}//{a} {b}//{b} {c}//{c}")?;
        } else {
            writeln!(out, "f {a} {b} {c}")?;
        }
    }
    Ok(())
}

/// Writes the solid surface `mesh` (m, f64) as OBJ (`v`, `f`, 1-based) with the given comment
/// lines; the numbers round-trip exactly.
pub fn write_tri_mesh<W: Write>(
    out: &mut W,
    comments: &[String],
    mesh: &crate::primitives::tri_mesh::TriMesh,
) -> std::io::Result<()> {
    for c in comments {
        writeln!(out, "# {c}")?;
    }
    for v in &mesh.vertices {
        writeln!(out, "v {} {} {}", v.x, v.y, v.z)?;
    }
    for t in &mesh.triangles {
        writeln!(out, "f {} {} {}", t[0] + 1, t[1] + 1, t[2] + 1)?;
    }
    Ok(())
}
