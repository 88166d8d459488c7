//! rankine: an offline production pipeline for turbulent SPH liquids.
//!
//! Data flows one way, and every arrow is a plain data type or a file on disk:
//!
//! ```text
//! scenes/x.toml --scene::load--> Scene --sim::World::new--> World --step() x N--> cache::CacheWriter
//!     --> DIR/frames/frame_NNNN.ply + DIR/stats.csv + DIR/checkpoint.bin
//! ```
//!
//! * [`scene`]: the TOML scene format (SI units, Z-up), validated with file/line/field errors.
//! * [`sim`]: IISPH (Ihmsen et al. 2014) with Akinci et al. 2012 boundaries and the Rankine vortex
//!   turbulence refinement of Wang et al. 2020; `sim::World::step` is the paper's Algorithm 1.
//! * [`cache`]: the on-disk frame cache, atomic writes, the resume checkpoint and `stats.csv`.
//! * [`io`]: file formats (binary PLY point clouds).
//! * [`simulate`]: the simulation stage end to end (scene -> cache), used by the CLI.
//! * [`study`]: variants of a scene run side by side, measured from their caches and charted.
//! * [`farm`]: a shot or a study as render-farm jobs (Slurm), and their progress.

// Casts between Real and f32/f64 are no-ops in one precision and needed in the other.
#![allow(clippy::unnecessary_cast)]

pub mod cache;
pub mod farm;
pub mod io;
pub mod meshing;
pub mod pipeline;
pub mod primitives;
pub mod scene;
pub mod sim;
pub mod simulate;
pub mod stop;
pub mod study;
pub mod surface;

/// Floating-point type of the particle state. `f32` by default (SIMD `Vec3A`, half the memory
/// traffic); build with `--features f64` for double precision. Reductions that steer the run
/// (density error, energies) are always accumulated in `f64`. See BENCHMARKS.md for the measured
/// cost and accuracy of both.
#[cfg(not(feature = "f64"))]
pub type Real = f32;
/// 3-vector of [`Real`]: `glam::Vec3A` (16-byte aligned, SIMD) in single precision.
#[cfg(not(feature = "f64"))]
pub type Vec3 = glam::Vec3A;
/// 3x3 matrix of [`Real`] (`glam::Mat3A` in single precision).
#[cfg(not(feature = "f64"))]
pub type Mat3 = glam::Mat3A;
/// 3x3 matrix of [`Real`] (double-precision build).
#[cfg(feature = "f64")]
pub type Mat3 = glam::DMat3;
/// Floating-point type of the particle state (double-precision build).
#[cfg(feature = "f64")]
pub type Real = f64;
/// 3-vector of [`Real`] (double-precision build).
#[cfg(feature = "f64")]
pub type Vec3 = glam::DVec3;

/// Converts a scene-file `[f64; 3]` (SI units) into the simulation vector type.
pub fn vec3(a: [f64; 3]) -> Vec3 {
    Vec3::new(a[0] as Real, a[1] as Real, a[2] as Real)
}
