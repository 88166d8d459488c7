//! Physics and correctness tests of rankine, one module per claim. They run in release mode
//! (`cargo test --release`): every simulation here is small enough for a 2-core machine.

mod bad_input;
mod common;
mod determinism;
mod emitters;
mod energy;
mod farm_cli;
mod foreign_caches;
mod fuzz_readers;
mod geometry_sources;
mod hardening;
mod hydrostatic;
mod impacts;
mod kernel;
mod martin_moyce;
mod mesh_cli;
mod moving_boundaries;
mod neighbors;
mod rankine_profile;
mod resume;
mod rigid_bodies;
mod scenes;
mod study_cli;
mod surface;
mod surface_tension;
mod taylor_green;
mod turbulence_models;
mod whitewater;
