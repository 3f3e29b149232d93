//! A sweep: a folder of tasks, each one scene run (a variant and seed of `compare`, a knob
//! setting of `tradeoff`), written once, run by a backend (this machine, `--jobs N`, or a
//! Slurm job array, [`super::slurm`]), and followed and collected from what the folder holds.
//!
//! A sweep folder holds:
//! - `sweep.json`: the [`Manifest`] (the study, the scene it was made from, the tasks). Its `id`
//!   is a checksum of the study and of every task's scene, so a folder holding another sweep is
//!   refused rather than mixed;
//! - per task, a folder with `scene.ron` (the task's whole scene: shapes, engine, dt, seed,
//!   mass), `task.json` (its [`TaskRecord`]: one [`Attempt`] per start, where and how it ended),
//!   `checkpoints/`, and, once it finished, `summary.json` and the run's other outputs;
//! - with Slurm, `sweep.sbatch`, `slurm.json` (the submissions) and `logs/task-<i>.out|err`.
//!
//! A task whose `summary.json` exists is finished and never rerun; any other resumes from its
//! newest checkpoint of the same scene ([`crate::run::run_or_resume`]). Collecting reads only
//! the summaries.

use super::compare::Variant;
use super::tradeoff::KnobMeta;
use crate::output::summary::Summary;
use crate::output::{io_at, PathIoError};
use crate::scene::{self, Scene};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};
use std::sync::Mutex;

/// The manifest's file name in a sweep folder.
pub const MANIFEST_FILE: &str = "sweep.json";
/// The manifest's `format` field.
pub const FORMAT: &str = "hopper-dem sweep";
/// The manifest version this build writes and reads.
pub const VERSION: u32 = 1;
/// A task's scene file in its folder.
pub const TASK_SCENE: &str = "scene.ron";
/// A task's record in its folder.
pub const TASK_RECORD: &str = "task.json";

/// Why a sweep could not be written, run, followed or collected.
#[derive(Debug, thiserror::Error)]
pub enum SweepError {
    /// A file could not be read or written.
    #[error(transparent)]
    Io(#[from] PathIoError),
    /// The folder holds no manifest.
    #[error("{}: no {MANIFEST_FILE}, so not a sweep folder (`compare` and `tradeoff` write one into their --out)", dir.display())]
    NotASweep {
        /// The folder.
        dir: PathBuf,
    },
    /// The manifest does not parse or is of another version.
    #[error("{}: {reason}", path.display())]
    BadManifest {
        /// The manifest.
        path: PathBuf,
        /// What is wrong and what to do.
        reason: String,
    },
    /// The folder holds another sweep.
    #[error("{} holds another sweep ({theirs}, id {their_id}); this one is {ours} (id {our_id}). Choose another --out, or delete the folder to start this one there", dir.display())]
    Another {
        /// The folder.
        dir: PathBuf,
        /// What the folder's sweep is.
        theirs: String,
        /// Its id.
        their_id: String,
        /// What this sweep is.
        ours: String,
        /// Its id.
        our_id: String,
    },
    /// No task of that index.
    #[error("{}: no task {index}; the sweep has tasks 0 to {}", dir.display(), n.saturating_sub(1))]
    NoTask {
        /// The sweep folder.
        dir: PathBuf,
        /// The index asked for.
        index: usize,
        /// Tasks in the sweep.
        n: usize,
    },
    /// A task's scene does not load.
    #[error("{}: {reason}", path.display())]
    Scene {
        /// The task's scene file.
        path: PathBuf,
        /// Why.
        reason: String,
    },
    /// A file could not be written (its path and the reason).
    #[error(transparent)]
    Write(#[from] crate::output::OutputError),
    /// A manifest or record could not be encoded as JSON.
    #[error("cannot encode as JSON: {0}")]
    Json(#[source] serde_json::Error),
}

/// What a sweep runs: the study and what its rows need besides the summaries.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(tag = "kind", rename_all = "lowercase")]
pub enum Study {
    /// `compare`: task `i` is variant `i / seeds.len()` with seed `seeds[i % seeds.len()]`.
    Compare {
        /// The variants, in table order.
        variants: Vec<Variant>,
        /// The seeds of every variant.
        seeds: Vec<u64>,
        /// The charge's scale factor.
        mass_scale: f64,
    },
    /// `tradeoff`: one task per knob setting, in table order.
    Tradeoff {
        /// Each task's family, knob, engine and dt.
        knobs: Vec<KnobMeta>,
        /// The charge's scale factor.
        mass_scale: f64,
    },
}

impl Study {
    /// One line: what the study is, for messages.
    pub fn describe(&self) -> String {
        match self {
            Study::Compare { variants, seeds, mass_scale } => format!(
                "compare of {} at mass scale {mass_scale}, {} seed(s)",
                variants.iter().map(|v| v.label.as_str()).collect::<Vec<_>>().join(", "),
                seeds.len()
            ),
            Study::Tradeoff { knobs, mass_scale } => {
                format!("tradeoff of {} settings at mass scale {mass_scale}", knobs.len())
            }
        }
    }
}

/// One task of a sweep.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct Task {
    /// Index (the Slurm array index).
    pub index: usize,
    /// Label, e.g. `coke-a@rapier seed 4`.
    pub label: String,
    /// Folder, relative to the sweep's.
    pub dir: PathBuf,
}

/// `sweep.json`.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct Manifest {
    /// Always [`FORMAT`].
    pub format: String,
    /// [`VERSION`] of the build that wrote it.
    pub version: u32,
    /// Checksum (CRC-32, hex) of the study and of every task's label and scene.
    pub id: String,
    /// The scene file the sweep was made from (relative paths in it resolve against it).
    pub scene_path: PathBuf,
    /// The study.
    pub study: Study,
    /// The tasks.
    pub tasks: Vec<Task>,
}

/// A sweep in memory: its manifest and every task's scene.
pub struct Sweep {
    /// The manifest.
    pub manifest: Manifest,
    /// Task `i`'s scene.
    pub scenes: Vec<Scene>,
}

fn scene_ron(s: &Scene) -> String {
    // The same serialisation the checkpoints hold, so run_or_resume recognises its own.
    ron::ser::to_string_pretty(&s.file, ron::ser::PrettyConfig::default()).unwrap_or_default()
}

impl Sweep {
    /// A sweep of `tasks` (label, folder relative to the sweep's, scene).
    pub fn new(scene_path: &Path, study: Study, tasks: Vec<(String, PathBuf, Scene)>) -> Sweep {
        let mut h = crc32fast::Hasher::new();
        h.update(serde_json::to_string(&study).unwrap_or_default().as_bytes());
        for (label, _, s) in &tasks {
            h.update(label.as_bytes());
            h.update(scene_ron(s).as_bytes());
        }
        let (meta, scenes): (Vec<Task>, Vec<Scene>) =
            tasks.into_iter().enumerate().map(|(index, (label, dir, s))| (Task { index, label, dir }, s)).unzip();
        let manifest = Manifest {
            format: FORMAT.into(),
            version: VERSION,
            id: format!("{:08x}", h.finalize()),
            scene_path: scene_path.to_path_buf(),
            study,
            tasks: meta,
        };
        Sweep { manifest, scenes }
    }

    /// Writes the sweep into `root`: each task's folder and scene, then the manifest. A folder
    /// holding this very sweep is kept as it is (finished tasks stay finished); one holding
    /// another is refused.
    pub fn write(&self, root: &Path) -> Result<(), SweepError> {
        let m = &self.manifest;
        match load_manifest(root) {
            Ok(old) if old.id == m.id => return Ok(()),
            Ok(old) => {
                return Err(SweepError::Another {
                    dir: root.to_path_buf(),
                    theirs: old.study.describe(),
                    their_id: old.id,
                    ours: m.study.describe(),
                    our_id: m.id.clone(),
                })
            }
            Err(SweepError::NotASweep { .. }) => {}
            Err(e) => return Err(e),
        }
        for (t, s) in m.tasks.iter().zip(&self.scenes) {
            let dir = root.join(&t.dir);
            std::fs::create_dir_all(&dir).map_err(io_at(&dir))?;
            let p = dir.join(TASK_SCENE);
            crate::output::write_atomic(&p, scene_ron(s).as_bytes())?;
        }
        let p = root.join(MANIFEST_FILE);
        let json = serde_json::to_vec_pretty(m).map_err(SweepError::Json)?;
        Ok(crate::output::write_atomic(&p, &json)?)
    }
}

/// Reads `root/sweep.json`.
pub fn load_manifest(root: &Path) -> Result<Manifest, SweepError> {
    let p = root.join(MANIFEST_FILE);
    let bytes = match std::fs::read(&p) {
        Ok(b) => b,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
            return Err(SweepError::NotASweep { dir: root.to_path_buf() })
        }
        Err(e) => return Err(io_at(&p)(e).into()),
    };
    let v: serde_json::Value = serde_json::from_slice(&bytes)
        .map_err(|e| SweepError::BadManifest { path: p.clone(), reason: format!("not JSON: {e}") })?;
    if v["format"] != FORMAT {
        return Err(SweepError::BadManifest {
            path: p,
            reason: format!("not a sweep manifest (format is not {FORMAT:?})"),
        });
    }
    if v["version"] != VERSION {
        return Err(SweepError::BadManifest {
            path: p,
            reason: format!(
                "sweep version {} written by another build; this build reads version {VERSION}: collect it with that build, or start the sweep again in a new folder",
                v["version"]
            ),
        });
    }
    serde_json::from_value(v).map_err(|e| SweepError::BadManifest { path: p, reason: e.to_string() })
}

/// Task `index` of the sweep in `root` and its scene.
pub fn load_task(root: &Path, m: &Manifest, index: usize) -> Result<(Task, Scene), SweepError> {
    let t =
        m.tasks.get(index).cloned().ok_or(SweepError::NoTask { dir: root.to_path_buf(), index, n: m.tasks.len() })?;
    let p = root.join(&t.dir).join(TASK_SCENE);
    let text = std::fs::read_to_string(&p).map_err(io_at(&p))?;
    let file = scene::ron_options()
        .from_str(&text)
        .map_err(|e| SweepError::Scene { path: p.clone(), reason: format!("does not parse: {e}") })?;
    let s = scene::from_file(&m.scene_path, file).map_err(|e| SweepError::Scene { path: p, reason: e.to_string() })?;
    Ok((t, s))
}

/// How an attempt ended.
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "lowercase")]
pub enum EndKind {
    /// summary.json written.
    Finished,
    /// Stopped by a signal with a checkpoint: resumes.
    Interrupted,
    /// Failed: rerunning repeats the failure until its cause is fixed.
    Failed,
}

/// The end of an attempt.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct Ended {
    /// Seconds since the Unix epoch.
    pub unix_s: f64,
    /// How.
    pub kind: EndKind,
    /// What the run said.
    pub message: String,
    /// The checkpoint the attempt resumed from, when it finished after resuming.
    pub resumed_from: Option<String>,
}

/// One start of a task.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct Attempt {
    /// Host name.
    pub host: String,
    /// Process id.
    pub pid: u32,
    /// Slurm job of the attempt (`<array job>_<index>`), when Slurm ran it.
    pub slurm_job: Option<String>,
    /// Seconds since the Unix epoch.
    pub started_unix_s: f64,
    /// How it ended (`None`: running, or killed without a word).
    pub ended: Option<Ended>,
}

/// `task.json`: every attempt of a task.
#[derive(Debug, Clone, Default, Serialize, Deserialize, PartialEq)]
pub struct TaskRecord {
    /// Oldest first.
    pub attempts: Vec<Attempt>,
}

/// Seconds since the Unix epoch.
pub(crate) fn now_unix_s() -> f64 {
    std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map_or(0.0, |d| d.as_secs_f64())
}

/// This machine's host name.
pub fn host_name() -> String {
    std::fs::read_to_string("/proc/sys/kernel/hostname")
        .map(|s| s.trim().to_string())
        .ok()
        .filter(|s| !s.is_empty())
        .or_else(|| std::env::var("HOSTNAME").ok())
        .unwrap_or_else(|| "unknown".into())
}

/// The record of the task in `dir` (empty when it never started).
pub fn read_record(dir: &Path) -> TaskRecord {
    std::fs::read(dir.join(TASK_RECORD)).ok().and_then(|b| serde_json::from_slice(&b).ok()).unwrap_or_default()
}

fn write_record(dir: &Path, r: &TaskRecord) -> Result<(), SweepError> {
    std::fs::create_dir_all(dir).map_err(io_at(dir))?;
    let p = dir.join(TASK_RECORD);
    let json = serde_json::to_vec_pretty(r).map_err(SweepError::Json)?;
    Ok(crate::output::write_atomic(&p, &json)?)
}

/// The summary of a finished task, if it finished.
pub fn finished(dir: &Path) -> Option<Summary> {
    std::fs::read(dir.join("summary.json")).ok().and_then(|b| serde_json::from_slice::<Summary>(&b).ok())
}

/// Why a run did not finish.
#[derive(Debug, Clone, PartialEq)]
pub enum RunFailure {
    /// Stopped by Ctrl-C or SIGTERM, with a checkpoint: goes on when run again.
    Interrupted(String),
    /// Failed.
    Failed(String),
}

impl std::fmt::Display for RunFailure {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            RunFailure::Interrupted(m) => write!(f, "interrupted: {m}"),
            RunFailure::Failed(m) => write!(f, "failed: {m}"),
        }
    }
}

/// Runs (or resumes, from its own checkpoints) one scene into `dir` on `threads` workers and
/// writes its outputs there.
pub fn run_in(label: &str, s: &Scene, dir: &Path, threads: usize) -> Result<Summary, RunFailure> {
    let failed = |e: String| RunFailure::Failed(format!("{label}: {e}"));
    crate::output::prepare_dir(dir).map_err(|e| failed(e.to_string()))?;
    eprintln!("{label}: started ({} engine, dt {:.3e} s, {threads} threads)", s.engine.name(), s.dt_s);
    let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().map_err(|e| failed(e.to_string()))?;
    let opts = crate::run::RunOptions { quiet: true, run_dir: Some(dir.to_path_buf()), ..Default::default() };
    let out = pool.install(|| crate::run::run_or_resume(s, &opts)).map_err(|e| match e {
        e @ crate::run::RunError::Interrupted { .. } => RunFailure::Interrupted(format!("{label}: {e}")),
        e => failed(e.to_string()),
    })?;
    crate::output::write_run(dir, &out.summary, &out.samples).map_err(|e| failed(e.to_string()))?;
    let feed = crate::measure::feed_fractions(s);
    crate::output::write_pictures(dir, &out.summary, &out.samples, &feed).map_err(|e| failed(e.to_string()))?;
    eprintln!(
        "{label}: done in {:.1} s, {} particles, segregation index {}",
        out.summary.wall_time,
        out.summary.n_particles,
        out.summary.segregation_index.map_or("-".into(), |x| format!("{x:.4}"))
    );
    Ok(out.summary)
}

/// Runs task `index` of the sweep in `root` on `threads` workers, resuming it where it left
/// off, and records the attempt in its `task.json`. A finished task is not rerun.
pub fn run_task(root: &Path, m: &Manifest, index: usize, threads: usize) -> Result<Summary, RunFailure> {
    let t = m.tasks.get(index).ok_or_else(|| {
        RunFailure::Failed(SweepError::NoTask { dir: root.to_path_buf(), index, n: m.tasks.len() }.to_string())
    })?;
    let dir = root.join(&t.dir);
    if let Some(done) = finished(&dir) {
        eprintln!("{}: finished before, not rerun ({})", t.label, dir.display());
        return Ok(done);
    }
    if crate::run::INTERRUPT.load(std::sync::atomic::Ordering::SeqCst) {
        return Err(RunFailure::Interrupted(format!("{}: not started (interrupted before)", t.label)));
    }
    let mut rec = read_record(&dir);
    let slurm_job = match (std::env::var("SLURM_ARRAY_JOB_ID"), std::env::var("SLURM_ARRAY_TASK_ID")) {
        (Ok(j), Ok(k)) => Some(format!("{j}_{k}")),
        _ => std::env::var("SLURM_JOB_ID").ok(),
    };
    rec.attempts.push(Attempt {
        host: host_name(),
        pid: std::process::id(),
        slurm_job,
        started_unix_s: now_unix_s(),
        ended: None,
    });
    write_record(&dir, &rec).map_err(|e| RunFailure::Failed(e.to_string()))?;
    // A scene that does not load is recorded as the attempt's failure, like a run that fails.
    let result = load_task(root, m, index)
        .map_err(|e| RunFailure::Failed(e.to_string()))
        .and_then(|(_, s)| run_in(&t.label, &s, &dir, threads));
    let (kind, message, resumed_from) = match &result {
        Ok(sum) => (EndKind::Finished, "finished".to_string(), sum.resumed_from.clone()),
        Err(RunFailure::Interrupted(m)) => (EndKind::Interrupted, m.clone(), None),
        Err(RunFailure::Failed(m)) => (EndKind::Failed, m.clone(), None),
    };
    if let Some(a) = rec.attempts.last_mut() {
        a.ended = Some(Ended { unix_s: now_unix_s(), kind, message, resumed_from });
    }
    write_record(&dir, &rec).map_err(|e| RunFailure::Failed(e.to_string()))?;
    result
}

/// Runs `n` jobs, `jobs` at a time, each on `threads` workers (default cores / jobs);
/// `f(i, threads)` runs job i.
pub fn run_parallel<T: Send>(
    n: usize,
    jobs: usize,
    threads: Option<usize>,
    f: impl Fn(usize, usize) -> T + Sync,
) -> Vec<Option<T>> {
    let jobs = jobs.clamp(1, n.max(1));
    let cores = std::thread::available_parallelism().map_or(2, |n| n.get());
    let threads = threads.unwrap_or(cores / jobs).max(1);
    let results: Mutex<Vec<Option<T>>> = Mutex::new((0..n).map(|_| None).collect());
    let next = Mutex::new(0usize);
    std::thread::scope(|sc| {
        for _ in 0..jobs {
            sc.spawn(|| loop {
                let i = {
                    let mut k = next.lock().unwrap_or_else(|e| e.into_inner());
                    let i = *k;
                    *k += 1;
                    i
                };
                if i >= n {
                    break;
                }
                let r = f(i, threads);
                results.lock().unwrap_or_else(|e| e.into_inner())[i] = Some(r);
            });
        }
    });
    results.into_inner().unwrap_or_else(|e| e.into_inner())
}

/// The local backend: runs every unfinished task of the sweep in `root`, `jobs` at a time on
/// `threads` workers each (default cores / jobs). Returns each task's failure, if it had one.
pub fn run_local(root: &Path, m: &Manifest, jobs: usize, threads: Option<usize>) -> Vec<Option<RunFailure>> {
    let results = run_parallel(m.tasks.len(), jobs, threads, |i, threads| run_task(root, m, i, threads).err());
    results.into_iter().map(|r| r.unwrap_or_else(|| Some(RunFailure::Failed("not run".into())))).collect()
}

/// Writes the sweep into `root`, runs every unfinished task here (`jobs` at a time) and returns
/// each task's outcome; an error when every `what` (run, variant) failed.
pub fn run_here(
    sw: &Sweep,
    root: &Path,
    jobs: usize,
    what: &str,
) -> Result<Vec<super::status::Outcome>, super::StudyError> {
    sw.write(root)?;
    let m = &sw.manifest;
    run_local(root, m, jobs, None);
    let done = super::status::outcomes(root, m, &super::status::states(root, m, &None));
    if done.iter().all(|d| d.is_err()) {
        let why: Vec<String> = done.into_iter().filter_map(|d| d.err()).collect();
        return Err(super::StudyError::AllFailed { what: what.to_string(), why });
    }
    Ok(done)
}
