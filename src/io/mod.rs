//! File formats.

pub mod bgeo;
pub mod obj;
pub mod obj_load;
pub mod ply;
pub mod vdb;
pub mod vtk;
