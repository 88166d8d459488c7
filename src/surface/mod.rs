//! The surface stage: particles -> anisotropic (or isotropic) kernels -> scalar field on a sparse
//! grid -> marching cubes -> a closed, oriented triangle mesh.

pub mod anisotropy;
pub mod attributes;
pub mod eigen;
pub mod field;
pub mod marching_cubes;
pub mod mesh;

use crate::primitives::neighbors;
use crate::{Real, Vec3};
use mesh::SurfaceMesh;
use std::time::{Duration, Instant};

/// Reconstruction parameters; lengths in multiples of the particle radius r where noted.
#[derive(Clone, Debug, PartialEq)]
pub struct SurfaceParams {
    /// Particle radius r (m).
    pub particle_radius: f64,
    /// Smoothing length in multiples of r; the kernel support is twice the smoothing length.
    /// Default 2 (support 4r, as the simulation).
    pub smoothing_length: f64,
    /// Marching-cubes cube size in multiples of r. Default 0.5.
    pub cube_size: f64,
    /// Iso value of the field, which is about 1 inside the fluid and 0 outside. Default `None`:
    /// calibrated so that the flat surface of a particle lattice lies one particle radius above
    /// its top layer (where the fluid volume ends), for the chosen kernel.
    pub iso: Option<f64>,
    /// Anisotropic kernels (Yu & Turk 2013); false for isotropic spheres. Default true.
    pub anisotropic: bool,
    /// Kernel-centre smoothing lambda (0..1). Default 0.9.
    pub lambda: f64,
    /// Largest ratio between the kernel's longest and shortest axis, k_r. Default 4.
    pub k_r: f64,
    /// Kernel scale of particles with fewer than `n_eps` neighbours, k_n. Default 0.5.
    pub k_n: f64,
    /// Neighbour count below which a particle gets the isotropic kernel k_n I. Default 25.
    pub n_eps: usize,
    /// Radius of the neighbourhood for the weighted PCA, in multiples of the kernel support.
    /// Default 1.5.
    pub anisotropy_radius: f64,
    /// Compute vertex normals from the field gradient. Default true.
    pub normals: bool,
    /// Taubin smoothing iterations. Default 0 (off).
    pub smoothing_iterations: usize,
    /// Remove connected components with fewer triangles than this. Default 0 (keep all).
    pub min_component_triangles: usize,
    /// Carry the particles' velocity and vorticity to the mesh vertices ([`attributes`]) when
    /// the particles have them. Default true.
    pub attributes: bool,
}

impl Default for SurfaceParams {
    fn default() -> Self {
        Self {
            particle_radius: 0.01,
            smoothing_length: 2.0,
            cube_size: 0.5,
            iso: None,
            anisotropic: true,
            lambda: 0.9,
            k_r: 4.0,
            k_n: 0.5,
            n_eps: 25,
            anisotropy_radius: 1.5,
            normals: true,
            smoothing_iterations: 0,
            min_component_triangles: 0,
            attributes: true,
        }
    }
}

impl SurfaceParams {
    /// Kernel support radius h = 2 smoothing_length r (m).
    pub fn support_radius(&self) -> f64 {
        2.0 * self.smoothing_length * self.particle_radius
    }

    /// Cube size c (m).
    pub fn cube(&self) -> f64 {
        self.cube_size * self.particle_radius
    }

    /// PCA neighbourhood radius (m).
    pub fn anisotropy_radius(&self) -> f64 {
        self.anisotropy_radius * self.support_radius()
    }

    /// The iso value in use: the given one or the flat-surface calibration.
    pub fn iso_value(&self) -> f64 {
        self.iso.unwrap_or_else(|| calibrate_iso(self))
    }

    /// Checks the parameters, returning (parameter, problem) for the first bad one.
    pub fn validate(&self) -> Result<(), (String, String)> {
        let pos = |name: &str, v: f64| {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                Err((name.to_string(), format!("must be positive, got {v}")))
            }
        };
        pos("particle-radius", self.particle_radius)?;
        pos("smoothing-length", self.smoothing_length)?;
        pos("cube-size", self.cube_size)?;
        if let Some(iso) = self.iso {
            if !(iso.is_finite() && iso > 0.0 && iso < 1.0) {
                return Err((
                    "iso".into(),
                    format!("must lie in (0, 1) (the field is ~1 inside the fluid), got {iso}"),
                ));
            }
        }
        if self.smoothing_length > 8.0 {
            return Err((
                "smoothing-length".into(),
                format!(
                    "{} r is wider than 8 particle radii: the surface blurs and each kernel touches (4 h / cube)^3 grid vertices",
                    self.smoothing_length
                ),
            ));
        }
        if self.cube_size < self.smoothing_length / 16.0 {
            return Err((
                "cube-size".into(),
                format!(
                    "{} r is finer than 1/16 of the smoothing length ({} r): the grid would need about {:.0} times the vertices of the default; use at least {} r",
                    self.cube_size,
                    self.smoothing_length,
                    (0.5 / self.cube_size).powi(3),
                    self.smoothing_length / 16.0
                ),
            ));
        }
        if self.smoothing_iterations > 1000 {
            return Err((
                "smoothing-iterations".into(),
                format!("{} is more than 1000", self.smoothing_iterations),
            ));
        }
        if self.cube_size > 4.0 * self.smoothing_length {
            return Err((
                "cube-size".into(),
                format!(
                    "{} r is coarser than the kernel support; use at most the smoothing length",
                    self.cube_size
                ),
            ));
        }
        if !(0.0..=1.0).contains(&self.lambda)
            || self.k_r < 1.0
            || self.k_n.is_nan()
            || self.k_n <= 0.0
            || self.anisotropy_radius < 1.0
        {
            return Err((
                "anisotropy".into(),
                "lambda in 0..1, k_r >= 1, k_n > 0, radius >= 1 support".into(),
            ));
        }
        Ok(())
    }
}

/// The field value one particle radius above the top layer of a flat lattice slab of spacing 2r,
/// evaluated exactly (not on the grid) with the kernels of `p`: the iso value at which a flat
/// fluid surface is reconstructed where the fluid volume ends.
pub fn calibrate_iso(p: &SurfaceParams) -> f64 {
    let d = 2.0 * p.particle_radius;
    let reach = (p.anisotropy_radius().max(p.support_radius()) / d).ceil() as i32 + 2;
    let mut pts = Vec::new();
    for i in -reach..=reach {
        for j in -reach..=reach {
            for k in -2 * reach..=0 {
                pts.push(Vec3::new(i as Real, j as Real, k as Real) * d as Real);
            }
        }
    }
    let cell = p.anisotropy_radius().max(p.support_radius()) as Real;
    let pts = neighbors::permute(&pts, &neighbors::z_order(&pts, cell));
    let k = anisotropy::kernels(&pts, p);
    let probe = Vec3::new(0.0, 0.0, p.particle_radius as Real);
    let inv_h = 1.0 / p.support_radius() as Real;
    (0..pts.len())
        .map(|j| {
            let r = probe - k.center[j];
            let q = match &k.g {
                Some(g) => (g[j] * r).length(),
                None => r.length() * inv_h,
            };
            (k.volume[j] * k.det[j] * anisotropy::unit_cubic(q)) as f64
        })
        .sum()
}

/// Wall time per stage and sizes of one reconstruction.
#[derive(Clone, Copy, Debug, Default)]
pub struct SurfaceStats {
    /// Particles in.
    pub particles: usize,
    /// Sparse grid blocks allocated.
    pub blocks: usize,
    /// Bytes of the field.
    pub field_bytes: usize,
    /// Kernel construction (neighbours, PCA).
    pub kernels: Duration,
    /// Field sampling.
    pub field: Duration,
    /// Marching cubes and mesh assembly.
    pub contour: Duration,
    /// Smoothing and cleanup.
    pub post: Duration,
}

/// Peak memory of the surface stage, as measured (peak RSS of `rankine mesh --frames N`,
/// 2026-12-17): a dam-break frame at r = 10 mm (22,500 particles) and at r = 6.25 mm (92,160),
/// cube sizes 0.15 r to 2 r. The process and the frame reader need about 4 MB; the kernels 220
/// to 330 B per particle; each sampled block of the grid 4.6 to 11 KB: 2 KB of field values
/// plus the triangles and vertices its surface becomes (more per block on coarse grids, where a
/// block holds more of the surface). Each constant is rounded up from the largest measurement,
/// so on fine grids the estimate is up to about 2.2 times the real peak (1355 MB estimated,
/// 609 MB measured at 0.15 r): a refusal near the limit can be overridden with
/// `RANKINE_MAX_MEMORY_MB`.
pub const BASE_BYTES: f64 = 8.0e6;
/// Surface-stage bytes per particle (kernels, neighbour lists); see [`BASE_BYTES`].
pub const PARTICLE_BYTES: f64 = 400.0;
/// Surface-stage bytes per sampled grid block (field and mesh); see [`BASE_BYTES`].
pub const BLOCK_BYTES: f64 = 12.0e3;

/// The surface of a frame would need more memory than the limit given to
/// [`reconstruct_within`].
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[error(
    "meshing {particles} particles at cube size {cube} m needs about {:.0} MB{}, but {:.0} MB are available",
    needed / 1.0e6,
    blocks.map(|b| format!(" ({b} sampled blocks of 8^3 grid vertices)")).unwrap_or_default(),
    available / 1.0e6
)]
pub struct TooLarge {
    /// Particles of the frame.
    pub particles: usize,
    /// Sampled grid blocks, when the grid was planned before the refusal.
    pub blocks: Option<usize>,
    /// Cube size (m).
    pub cube: f64,
    /// Estimated peak (bytes).
    pub needed: f64,
    /// The limit (bytes).
    pub available: f64,
}

/// Reconstructs the surface of the particles at `positions` (m), without a memory limit or
/// vertex attributes.
pub fn reconstruct(positions: &[[f32; 3]], p: &SurfaceParams) -> (SurfaceMesh, SurfaceStats) {
    reconstruct_within(positions, None, p, None).expect("no memory limit was set")
}

/// Reconstructs the surface of the particles at `positions` (m), with the vertex attributes of
/// `fields` (same particle order) when `p.attributes` asks for them, refusing before the large
/// allocations when the estimated peak ([`BASE_BYTES`], [`PARTICLE_BYTES`] per particle,
/// [`BLOCK_BYTES`] per sampled block, counted once the narrow band is known) exceeds `limit`
/// bytes.
pub fn reconstruct_within(
    positions: &[[f32; 3]],
    fields: Option<&attributes::ParticleFields>,
    p: &SurfaceParams,
    limit: Option<f64>,
) -> Result<(SurfaceMesh, SurfaceStats), TooLarge> {
    let mut stats = SurfaceStats {
        particles: positions.len(),
        ..Default::default()
    };
    if positions.is_empty() {
        return Ok((SurfaceMesh::default(), stats));
    }
    let base = BASE_BYTES + PARTICLE_BYTES * positions.len() as f64;
    let too_large = |blocks: Option<usize>| TooLarge {
        particles: positions.len(),
        blocks,
        cube: p.cube(),
        needed: base + BLOCK_BYTES * blocks.unwrap_or(0) as f64,
        available: limit.unwrap_or(f64::INFINITY),
    };
    if limit.is_some_and(|l| base > l) {
        return Err(too_large(None));
    }
    let max_blocks = limit.map_or(usize::MAX, |l| ((l - base) / BLOCK_BYTES) as usize);
    let t = Instant::now();
    let pts: Vec<Vec3> = positions
        .iter()
        .map(|x| Vec3::new(x[0] as Real, x[1] as Real, x[2] as Real))
        .collect();
    let cell = p.anisotropy_radius().max(p.support_radius()) as Real;
    let perm = neighbors::z_order(&pts, cell);
    let pts = neighbors::permute(&pts, &perm);
    let fields = fields
        .filter(|_| p.attributes)
        .map(|f| attributes::ParticleFields {
            velocity: neighbors::permute(&f.velocity, &perm),
            vorticity: neighbors::permute(&f.vorticity, &perm),
        });
    let kernels = anisotropy::kernels(&pts, p);
    stats.kernels = t.elapsed();

    let t = Instant::now();
    let iso = p.iso_value() as Real;
    let field = field::sample(&kernels, p.cube() as Real, iso, max_blocks)
        .map_err(|blocks| too_large(Some(blocks)))?;
    log::debug!(
        "{} of {} particles near the surface; {} sampled blocks, {} interior blocks",
        kernels.surface.iter().filter(|&&s| s).count(),
        kernels.surface.len(),
        field.blocks.len(),
        field.interior_blocks()
    );
    let kernels = fields.as_ref().map(|_| kernels);
    stats.blocks = field.blocks.len();
    stats.field_bytes = field.memory();
    stats.field = t.elapsed();

    let t = Instant::now();
    let blocks = marching_cubes::contour(&field, iso);
    let mut mesh = mesh::assemble(&field, iso, blocks, p.normals);
    stats.contour = t.elapsed();

    let t = Instant::now();
    mesh.remove_small_components(p.min_component_triangles);
    mesh.taubin_smooth(p.smoothing_iterations);
    if let (Some(k), Some(f)) = (&kernels, &fields) {
        mesh.attributes = Some(attributes::interpolate(k, f, &mesh.vertices));
    }
    stats.post = t.elapsed();
    Ok((mesh, stats))
}
