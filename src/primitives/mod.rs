//! Primitives shared by the simulation and the surface stage, and the types the file readers load
//! into: the smoothing kernel, the uniform neighbour grid and compact neighbour lists, the
//! seeding lattice's site neighbourhood, triangle meshes and the zero level set of a voxel grid. Nothing here knows about scenes, caches or
//! files.

pub mod kernel;
pub mod lattice;
pub mod level_set;
pub mod neighbors;
pub mod tri_mesh;
