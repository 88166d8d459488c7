//! File formats.

pub mod obj;
pub mod ply;
