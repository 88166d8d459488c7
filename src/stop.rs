//! Cooperative stop on request. The CLI raises the flag on SIGTERM and SIGINT, which is how a
//! scheduler preempts, requeues or cancels a job. Long loops check it between units of work
//! that are written atomically (a simulated frame, a mesh), so a stop costs at most the unit in
//! progress and a rerun continues from there.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, LazyLock};

static STOP: LazyLock<Arc<AtomicBool>> = LazyLock::new(|| Arc::new(AtomicBool::new(false)));

/// The process-wide stop flag; hand it to a signal handler.
pub fn flag() -> Arc<AtomicBool> {
    STOP.clone()
}

/// True once a stop was requested.
pub fn requested() -> bool {
    STOP.load(Ordering::SeqCst)
}
