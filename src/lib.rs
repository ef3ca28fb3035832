//! # vibrobowl
//!
//! A discrete element method (DEM) engine for the media (rigid spheres) of a bowl-type vibratory finishing
//! machine, after "Discrete element modeling of 3D media motion in vibratory finishing process" (excerpt in
//! the project's shared reference folder).
//!
//! The crate is library first. The engine (`scene`, `world`, `contact`, `geometry`, `neighbour`,
//! `integrate`, `step`, `diagnostics`) knows nothing of windows, GPUs or Rerun; the command line, the app,
//! the sinks and the GPU backend (`gpu`, feature `gpu`: the same step in wgpu compute shaders) are layers
//! over it.
//!
//! ## Units
//! SI everywhere inside: m, kg, s, N, Pa, rad. A preset key in another unit says so in its name
//! (`phase_deg`); the conversion happens when the preset is read, nowhere else.
//!
//! ## Data flow
//! preset (TOML) -> [`scene::Scene`] (validated) -> [`world::World`] -> [`step::Engine`] -> snapshots ->
//! sinks ([`io`]).
//!
//! ## Composed contact laws
//! Like LIGGGHTS' `pair_style gran model hertz tangential history`, a contact law is built from a normal,
//! a tangential and a rolling part ([`contact::ContactLaw`]); every combination is monomorphised and the
//! scene's combination is picked once per run ([`step::build_stepper`]). An `Off` part is a zero-sized
//! type with `()` history: no code and no memory in the loop.

#[cfg(feature = "gui")]
pub mod app;
pub mod contact;
pub mod diagnostics;
pub mod error;
pub mod geometry;
#[cfg(feature = "gpu")]
pub mod gpu;
pub mod integrate;
pub mod io;
pub mod machine;
pub mod neighbour;
#[cfg(feature = "rerun")]
pub mod rerun_sink;
pub mod runner;
pub mod scene;
pub mod step;
pub mod study;
pub mod surface;
pub mod sweep;
pub mod world;

pub use error::{Error, Result};
