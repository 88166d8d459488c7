//! Cooperative stop on request. A caller hands a [`StopToken`] to a long job and raises it from
//! anywhere (the CLI does so on SIGTERM and SIGINT, which is how a scheduler preempts, requeues or
//! cancels a job). Long loops check it between units of work that are written atomically (a
//! simulated frame, a mesh), so a stop costs at most the unit in progress and a rerun continues
//! from there.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

/// A stop request shared between a job and whoever may stop it. Clones share the request.
#[derive(Clone, Debug, Default)]
pub struct StopToken(Arc<AtomicBool>);

impl StopToken {
    /// A token nobody has raised yet.
    pub fn new() -> Self {
        Self::default()
    }

    /// Asks the job to stop after the unit of work in progress.
    pub fn request(&self) {
        self.0.store(true, Ordering::SeqCst);
    }

    /// True once a stop was requested.
    pub fn requested(&self) -> bool {
        self.0.load(Ordering::SeqCst)
    }

    /// The underlying flag, for a signal handler to raise.
    pub fn flag(&self) -> Arc<AtomicBool> {
        self.0.clone()
    }
}
