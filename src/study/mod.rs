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

use std::path::PathBuf;

/// Why a study cannot be set up, run or collected; each message names the argument, file or
/// run at fault.
#[derive(Debug, thiserror::Error)]
pub enum StudyError {
    /// A command argument is wrong: which one (`--shapes`, `--seeds`, ...) and what to give.
    #[error("{arg}: {reason}")]
    Arg {
        /// The argument, as typed.
        arg: &'static str,
        /// What is wrong and what to do.
        reason: String,
    },
    /// A file or folder could not be read or written.
    #[error(transparent)]
    Io(#[from] crate::output::PathIoError),
    /// An output file could not be written.
    #[error(transparent)]
    Output(#[from] crate::output::OutputError),
    /// A variant's scene does not validate.
    #[error(transparent)]
    Scene(#[from] crate::scene::SceneError),
    /// A shape could not be generated.
    #[error("shape generation: {0}")]
    Shape(#[from] crate::shape::gen::GenError),
    /// The CSV writer failed.
    #[error("csv: {0}")]
    Csv(#[from] csv::Error),
    /// The sweep folder could not be used.
    #[error(transparent)]
    Sweep(#[from] sweep::SweepError),
    /// A run of the study (a benchmark's settling) failed.
    #[error(transparent)]
    Run(#[from] crate::run::RunError),
    /// An engine could not be built or stepped.
    #[error(transparent)]
    Engine(#[from] crate::engine::EngineError),
    /// The folder holds a sweep of another study.
    #[error("{}: the sweep is a {found}, not a {wanted}", dir.display())]
    WrongStudy {
        /// The sweep folder.
        dir: PathBuf,
        /// What it holds.
        found: String,
        /// What the command collects.
        wanted: &'static str,
    },
    /// Every task of a sweep failed; their reasons.
    #[error("every {what} failed:\n{}", why.join("\n"))]
    AllFailed {
        /// What a task is called ("run", "variant").
        what: String,
        /// Each task's reason.
        why: Vec<String>,
    },
    /// The worker threads could not be started.
    #[error("cannot start {threads} threads: {source}")]
    Threads {
        /// Threads asked for.
        threads: usize,
        /// The cause.
        #[source]
        source: rayon::ThreadPoolBuildError,
    },
}
