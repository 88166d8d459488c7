//! File formats.

pub mod obj;
pub mod obj_load;
pub mod ply;
pub mod vdb;
