//! Where each task of a sweep stands, read from its folder (summary, record, checkpoints, log)
//! and, for a sweep on Slurm, from the queue ([`super::slurm::queue`]); and the outcomes that
//! collecting turns into rows.

use super::sweep::{read_record, EndKind, Manifest};
use crate::output::summary::Summary;
use serde::Serialize;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// Lines of a failed task's log shown in its status.
pub const LOG_TAIL_LINES: usize = 8;

/// A task's state.
#[derive(Debug, Clone, Serialize, PartialEq)]
#[serde(tag = "state", rename_all = "lowercase")]
pub enum TaskState {
    /// `summary.json` exists.
    Finished,
    /// Waiting in the Slurm queue.
    Queued {
        /// Slurm job, `<array job>_<index>`.
        job: String,
        /// Slurm's reason (Resources, Priority, BeginTime, ...).
        reason: String,
    },
    /// Running now.
    Running {
        /// Where: the Slurm job and node, or the host and process.
        at: String,
    },
    /// Stopped before the end with its checkpoints: the next run resumes it.
    Interrupted {
        /// What stopped it.
        why: String,
        /// Checkpoints in its folder.
        checkpoints: usize,
    },
    /// Failed; the reason and the last lines of its log.
    Failed {
        /// What the run said.
        message: String,
        /// The last lines of `logs/task-<i>.err`, if Slurm ran it.
        log_tail: Vec<String>,
    },
    /// Never started.
    Missing,
}

impl TaskState {
    /// The state's name.
    pub fn name(&self) -> &'static str {
        match self {
            TaskState::Finished => "finished",
            TaskState::Queued { .. } => "queued",
            TaskState::Running { .. } => "running",
            TaskState::Interrupted { .. } => "interrupted",
            TaskState::Failed { .. } => "failed",
            TaskState::Missing => "missing",
        }
    }

    /// One line of detail.
    pub fn detail(&self) -> String {
        match self {
            TaskState::Finished | TaskState::Missing => String::new(),
            TaskState::Queued { job, reason } => format!("job {job} ({reason})"),
            TaskState::Running { at } => at.clone(),
            TaskState::Interrupted { why, checkpoints } => {
                format!("{checkpoints} checkpoint(s); resumes when run again; {why}")
            }
            TaskState::Failed { message, .. } => message.replace('\n', " "),
        }
    }
}

/// A Slurm queue entry of a task: state (PENDING, RUNNING, ...), job and reason or node.
#[derive(Debug, Clone, PartialEq)]
pub struct QueueEntry {
    /// `<array job>_<index>`.
    pub job: String,
    /// Slurm's state name.
    pub state: String,
    /// Slurm's reason (pending) or node list (running).
    pub reason: String,
}

/// The queue as far as it is known: `None` where it could not be asked (no Slurm).
pub type Queue = Option<BTreeMap<usize, QueueEntry>>;

/// The path of a task's Slurm log (`ext` "out" or "err").
pub fn log_path(root: &Path, index: usize, ext: &str) -> PathBuf {
    root.join("logs").join(format!("task-{index}.{ext}"))
}

fn tail(path: &Path, n: usize) -> Vec<String> {
    let text = std::fs::read_to_string(path).unwrap_or_default();
    let lines: Vec<&str> = text.lines().filter(|l| !l.trim().is_empty()).collect();
    lines[lines.len().saturating_sub(n)..].iter().map(|s| s.to_string()).collect()
}

fn process_alive(pid: u32) -> bool {
    Path::new("/proc").join(pid.to_string()).exists()
}

/// The state of task `index`.
pub fn task_state(root: &Path, m: &Manifest, index: usize, queue: &Queue) -> TaskState {
    let t = &m.tasks[index];
    let dir = root.join(&t.dir);
    if dir.join("summary.json").exists() {
        return TaskState::Finished;
    }
    if let Some(e) = queue.as_ref().and_then(|q| q.get(&index)) {
        if e.state == "PENDING" || e.state == "REQUEUED" || e.state == "REQUEUE_HOLD" {
            return TaskState::Queued { job: e.job.clone(), reason: e.reason.clone() };
        }
        return TaskState::Running { at: format!("Slurm job {} on {} ({})", e.job, e.reason, e.state.to_lowercase()) };
    }
    let rec = read_record(&dir);
    let checkpoints = || crate::run::checkpoint::list(&dir).len();
    let Some(last) = rec.attempts.last() else { return TaskState::Missing };
    match &last.ended {
        Some(e) if e.kind == EndKind::Failed => TaskState::Failed {
            message: e.message.clone(),
            log_tail: tail(&log_path(root, index, "err"), LOG_TAIL_LINES),
        },
        Some(e) if e.kind == EndKind::Interrupted => {
            TaskState::Interrupted { why: e.message.clone(), checkpoints: checkpoints() }
        }
        Some(_) => TaskState::Failed {
            message: "its record says finished but summary.json is missing (deleted?); running it again redoes it"
                .into(),
            log_tail: vec![],
        },
        None => {
            let here = last.host == super::sweep::host_name();
            let alive = match (&last.slurm_job, queue) {
                // Slurm ran it and the queue no longer lists it.
                (Some(_), Some(_)) => false,
                // Slurm ran it and the queue cannot be asked: trust the record.
                (Some(_), None) => true,
                (None, _) => !here || process_alive(last.pid),
            };
            if alive {
                let at = match &last.slurm_job {
                    Some(j) => format!("Slurm job {j} on {} (from its record)", last.host),
                    None => format!("process {} on {}", last.pid, last.host),
                };
                TaskState::Running { at }
            } else {
                TaskState::Interrupted {
                    why: "it stopped without recording an end (killed: SIGKILL, out of memory, a lost node?)".into(),
                    checkpoints: checkpoints(),
                }
            }
        }
    }
}

/// Every task's state.
pub fn states(root: &Path, m: &Manifest, queue: &Queue) -> Vec<TaskState> {
    (0..m.tasks.len()).map(|i| task_state(root, m, i, queue)).collect()
}

/// A finished task's summary and folder, or why there is none.
pub type Outcome = Result<(Summary, PathBuf), String>;

/// What collecting gives each task: its summary if it finished, else its state in words.
pub fn outcomes(root: &Path, m: &Manifest, states: &[TaskState]) -> Vec<Outcome> {
    m.tasks
        .iter()
        .zip(states)
        .map(|(t, st)| {
            let dir = root.join(&t.dir);
            match st {
                TaskState::Finished => super::sweep::finished(&dir)
                    .map(|s| (s, dir.clone()))
                    .ok_or_else(|| format!("{}: summary.json does not parse", dir.display())),
                TaskState::Failed { message, .. } => Err(format!("failed: {message}")),
                other => Err(format!("not finished: {}", other.name())),
            }
        })
        .collect()
}

/// The status table as text: one line per task, then the counts.
pub fn table(root: &Path, m: &Manifest, states: &[TaskState]) -> String {
    let mut s = format!("{} ({}), {} tasks, in {}\n", m.study.describe(), m.id, m.tasks.len(), root.display());
    s += &format!("{:>5}  {:<11}  {:<40}  {}\n", "task", "state", "label", "detail");
    for (t, st) in m.tasks.iter().zip(states) {
        s += &format!("{:>5}  {:<11}  {:<40}  {}\n", t.index, st.name(), t.label, st.detail());
        if let TaskState::Failed { log_tail, .. } = st {
            for l in log_tail {
                s += &format!("{:>5}  | {l}\n", "");
            }
        }
    }
    let mut counts: BTreeMap<&str, usize> = BTreeMap::new();
    for st in states {
        *counts.entry(st.name()).or_default() += 1;
    }
    let c: Vec<String> = counts.iter().map(|(k, n)| format!("{n} {k}")).collect();
    s += &format!("{}\n", c.join(", "));
    s
}
