//! Studies: many runs of one scene, and what they show together.
//! - [`sweep`]: a folder of tasks, written once, run by a backend, resumed and collected;
//!   [`status`] tells where each task stands; [`slurm`] runs a sweep as a Slurm job array;
//! - [`compare`]: one scene over shapes and engines, with seeds, side by side;
//! - [`tradeoff`]: the speed knobs (dt, stiffness, engine, hull resolution) against their error;
//! - [`bench`]: the benchmark beds and their throughput.

pub mod bench;
pub mod compare;
pub mod slurm;
pub mod status;
pub mod sweep;
pub mod tradeoff;
