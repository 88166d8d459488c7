//! Pressure solvers: they turn the advected velocity into a pressure acceleration that makes the
//! predicted density match the rest density.

pub mod dfsph;
pub mod iisph;

/// What one pressure solve did.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct SolveStats {
    /// Jacobi iterations performed.
    pub iterations: u32,
    /// Final predicted average compression (fraction of rho0).
    pub avg_error: f64,
    /// Final predicted maximum compression (fraction of rho0).
    pub max_error: f64,
}
