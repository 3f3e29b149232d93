//! hopper-dem: discrete-element simulation of hopper charging and discharging, and of the size
//! segregation it produces.
//!
//! Units: SI throughout, f64 state (see [`units`]); one vector type ([`math`]). Module map:
//! - [`scene`]: RON scene files, validation, derived quantities; [`format`]: the RON dialect;
//! - [`material`]: contact laws (Hertz-Mindlin, rolling resistance) and time-step limits;
//! - [`shape`]: convex hulls for non-spherical particles;
//! - [`geometry`]: analytic walls; [`insert`]: packed fills and pour streams;
//! - [`engine`]: the engine trait, the sphere engine and the rapier (polyhedral) engine;
//! - [`run`]: stages and the run driver; [`measure`]: segregation and flow; [`output`]: files;
//! - [`study`]: sweeps of many runs (on this machine or a Slurm cluster): `compare` over shapes
//!   and engines with seeds, `tradeoff` of the speed knobs, the benchmarks.
//!
//! The command line (`src/cli/`) is the binary's, not the library's.
#![warn(missing_docs)]
#![deny(bare_trait_objects)]
// Scene errors carry the file text for their snippet; they are built once, on the cold path.
#![allow(clippy::result_large_err)]

pub mod engine;
pub mod format;
pub mod geometry;
pub mod insert;
pub mod material;
pub mod math;
pub mod measure;
pub mod output;
pub mod run;
pub mod scene;
pub mod shape;
pub mod study;
pub mod units;
pub mod verify;
