//! Reading OpenVDB float level sets with vdb-rs, refusing what vdb-rs would read wrongly.
//!
//! vdb-rs 0.6 reads full-float grids only: half-float grids fail, rotated (affine) or
//! non-uniformly scaled transforms panic, vector grids come back silently empty, and the tree's
//! background value is discarded. Each case is detected here before any value is read, from the
//! grid descriptor and from the grid header in the file (a few fields read by hand, because
//! vdb-rs does not expose them), and refused with a message that says how to fix the file.

use crate::primitives::level_set;
use crate::primitives::tri_mesh::TriMesh;
use std::fs::File;
use std::io::{self, BufReader, Read, Seek, SeekFrom};
use std::path::{Path, PathBuf};
use vdb_rs::{Map, VdbLevel, VdbReader};

/// The active voxels of a narrow-band level set.
pub struct LevelSetVoxels {
    /// Voxel size (m).
    pub voxel_size: f64,
    /// World position of the centre of voxel (0, 0, 0) (m).
    pub translation: [f64; 3],
    /// Background value (m): the distance the narrow band is clamped to.
    pub background: f32,
    /// Index coordinates and signed distance values (m) of the active voxels.
    pub voxels: Vec<([i32; 3], f32)>,
}

fn u32_le(r: &mut impl Read) -> io::Result<u32> {
    let mut b = [0u8; 4];
    r.read_exact(&mut b)?;
    Ok(u32::from_le_bytes(b))
}

fn string(r: &mut impl Read) -> io::Result<String> {
    let mut b = vec![0u8; (u32_le(r)? as usize).min(1 << 16)];
    r.read_exact(&mut b)?;
    Ok(String::from_utf8_lossy(&b).into_owned())
}

/// The transform's map type and the tree's background value, read from the grid header at
/// `grid_pos` (the background is NaN for maps vdb-rs cannot read).
fn peek_grid(path: &Path, grid_pos: u64, file_version: u32) -> io::Result<(String, f32)> {
    let mut r = BufReader::new(File::open(path)?);
    r.seek(SeekFrom::Start(grid_pos))?;
    if file_version >= 222 {
        u32_le(&mut r)?; // per-grid compression flags
    }
    for _ in 0..u32_le(&mut r)? {
        // Grid metadata: name, type, byte count, bytes.
        string(&mut r)?;
        string(&mut r)?;
        let n = u32_le(&mut r)?;
        r.seek_relative(n as i64)?;
    }
    let map = string(&mut r)?;
    let dvec3s = match map.as_str() {
        "UniformScaleMap" => 5,
        "UniformScaleTranslateMap" | "ScaleTranslateMap" => 6,
        _ => return Ok((map, f32::NAN)),
    };
    r.seek_relative(dvec3s * 24)?;
    u32_le(&mut r)?; // buffer count
    Ok((map, f32::from_bits(u32_le(&mut r)?)))
}

/// A VDB file could not be read as a level set. The message names the file, what is wrong and
/// the fix; an I/O cause is kept as the source.
#[derive(Debug, thiserror::Error)]
#[error("{}: {message}", path.display())]
pub struct VdbError {
    /// The file.
    pub path: PathBuf,
    /// What is wrong, and the fix.
    pub message: String,
    /// The I/O error behind it, if any.
    #[source]
    pub source: Option<std::io::Error>,
}

/// Runs `f`, turning a panic inside vdb-rs (it panics on some damaged files) into `None` without
/// printing the panic message: the caller reports the file by name instead. The panic hook is
/// process-wide, so it is swapped only around the call.
fn quietly<T>(f: impl FnOnce() -> T) -> Option<T> {
    let hook = std::panic::take_hook();
    std::panic::set_hook(Box::new(|_| {}));
    let result = std::panic::catch_unwind(std::panic::AssertUnwindSafe(f));
    std::panic::set_hook(hook);
    result.ok()
}

/// Reads grid `grid` (or the file's only grid) of the `.vdb` file at `path`.
pub fn read_voxels(path: &Path, grid: Option<&str>) -> Result<LevelSetVoxels, VdbError> {
    let err = |message: String| VdbError {
        path: path.to_path_buf(),
        message,
        source: None,
    };
    let mut file = File::open(path).map_err(|e| VdbError {
        path: path.to_path_buf(),
        message: format!(
            "cannot open the VDB file ({e}). Fix: check the path (relative paths start at the scene file's folder)"
        ),
        source: Some(e),
    })?;
    // vdb-rs's own signature check accepts foreign files: check it here.
    let mut magic = [0u8; 8];
    if file.read_exact(&mut magic).is_err() || u64::from_le_bytes(magic) != 0x5644_4220 {
        return Err(err(
            "is not an OpenVDB file. Fix: give the path of a .vdb level set written by OpenVDB (Houdini, Blender, pyopenvdb)".into(),
        ));
    }
    file.rewind().map_err(|e| err(e.to_string()))?;
    let mut vdb = quietly(|| VdbReader::new(BufReader::new(file)))
        .ok_or_else(|| err("unreadable VDB file: the VDB reader failed on its header".into()))?
        .map_err(|e| err(format!("unreadable VDB file: {e}")))?;
    let mut names = vdb.available_grids();
    names.sort();
    let name = match grid {
        Some(g) => g.to_string(),
        None if names.len() == 1 => names[0].clone(),
        None => {
            return Err(err(format!(
                "holds {} grids {names:?}. Fix: name the level set with `grid = \"...\"`",
                names.len()
            )))
        }
    };
    let gd = vdb.grid_descriptors.get(&name).ok_or_else(|| {
        err(format!(
            "has no grid {name:?}; its grids are {names:?}. Fix: correct `grid`"
        ))
    })?;
    let class = match gd.meta_data.0.get("class") {
        Some(vdb_rs::MetadataValue::String(s)) => s.clone(),
        _ => "unknown".into(),
    };
    let (map, background) = peek_grid(path, gd.grid_pos, gd.file_version).map_err(|e| {
        err(format!(
            "grid {name:?}: truncated or unreadable header ({e})"
        ))
    })?;
    let refuse = |why: String| Err(err(format!("grid {name:?}: {why}")));
    if gd.meta_data.is_half_float() || gd.grid_type.ends_with("_HalfFloat") {
        return refuse("is saved as half float, which cannot be read. Fix: save it at full float precision (Houdini: VDB > 32-bit; Python: grid.saveFloatAsHalf = False)".into());
    }
    if gd.grid_type != "Tree_float_5_4_3" {
        return refuse(format!(
            "holds {:?} values; an obstacle needs a float level set (Tree_float_5_4_3). Fix: convert it to an SDF level set (Houdini: VDB from Polygons, distance field)",
            gd.grid_type
        ));
    }
    if class != "level set" {
        return refuse(format!(
            "has grid class {class:?}; an obstacle needs a level set (signed distance). Fix: convert it (e.g. OpenVDB's fog-to-SDF or VDB from Polygons)"
        ));
    }
    if !gd.instance_parent.is_empty() {
        return refuse(format!(
            "is an instance of grid {:?}, which is not supported. Fix: save the grid itself",
            gd.instance_parent
        ));
    }
    if !background.is_finite() {
        return refuse(format!(
            "has a {map} transform; only axis-aligned voxels (uniform scale and translation) can be read. Fix: resample the grid without rotation and place it with the scene's `transform` instead"
        ));
    }
    let g = quietly(|| vdb.read_grid::<f32>(&name))
        .ok_or_else(|| err(format!("grid {name:?}: the VDB reader failed on this grid")))?
        .map_err(|e| err(format!("grid {name:?}: {e}")))?;
    let (scale, translation) = match &g.transform {
        Map::UniformScaleMap { voxel_size, .. } => (voxel_size.to_array(), [0.0; 3]),
        Map::ScaleTranslateMap {
            voxel_size,
            translation,
            ..
        } => (voxel_size.to_array(), translation.to_array()),
    };
    if scale[0] <= 0.0
        || scale
            .iter()
            .any(|&s| (s - scale[0]).abs() > 1e-9 * scale[0])
    {
        return refuse(format!(
            "has voxel size {scale:?}, which is not uniform. Fix: resample to cubic voxels"
        ));
    }
    let mut voxels = Vec::new();
    for (p, v, level) in g.iter() {
        if level != VdbLevel::Voxel {
            return refuse("has active tiles, so it is not a narrow-band level set. Fix: rebuild it as a narrow-band SDF".into());
        }
        voxels.push(([p.x as i32, p.y as i32, p.z as i32], v));
    }
    if voxels.is_empty() {
        return refuse("has no active voxels".into());
    }
    Ok(LevelSetVoxels {
        voxel_size: scale[0],
        translation,
        background,
        voxels,
    })
}

/// The zero level set of a VDB grid as a closed triangle mesh (m).
pub fn load_level_set(path: &Path, grid: Option<&str>) -> Result<TriMesh, VdbError> {
    let ls = read_voxels(path, grid)?;
    let mesh = level_set::zero_surface(&ls.voxels, ls.voxel_size, ls.translation);
    if mesh.triangles.is_empty() {
        return Err(VdbError {
            path: path.to_path_buf(),
            message: "the level set has no zero crossing inside its narrow band (no surface)"
                .into(),
            source: None,
        });
    }
    Ok(mesh)
}
