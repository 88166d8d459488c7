//! Everything about solids: their shapes (analytic, triangle meshes with distance grids), the
//! scene's solids with their scripted or free motion, rigid-body dynamics, the Akinci boundary
//! particles that represent them to the fluid, and the coupling between fluid and solids
//! (pressure forces, contacts, the leak guard).

pub mod bodies;
pub mod boundary;
mod coupling;
pub mod geometry;
pub mod motion;
pub mod render_mesh;
pub mod rigid;
pub mod solid_mesh;
