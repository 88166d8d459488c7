//! Pressure solvers: they turn the advected velocity into a pressure acceleration that makes the
//! predicted density match the rest density.

pub mod dfsph;
pub mod iisph;
