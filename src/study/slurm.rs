//! The Slurm backend of a sweep: a job-array script (`sweep.sbatch`, one array task per sweep
//! task, each running `hopper-dem sweep run-task DIR --index $SLURM_ARRAY_TASK_ID`), its
//! submission with `sbatch`, the queue as `squeue` tells it, and waiting for the array to drain.
//!
//! Tasks are requeueable (`--requeue`): a task that is requeued, preempted or reaches its time
//! limit gets SIGTERM (at the limit 120 s before it, `--signal=B:TERM@120`), writes a
//! checkpoint and stops; run again it resumes from that checkpoint. Logs append
//! (`--open-mode=append`), so every attempt of a task is in `logs/task-<i>.out|err`.

use super::status::{Queue, QueueEntry};
use super::sweep::Manifest;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::Command;

/// The job script's file name in the sweep folder.
pub const SCRIPT: &str = "sweep.sbatch";
/// The submissions' file name in the sweep folder.
pub const SUBMISSIONS: &str = "slurm.json";
/// Seconds before the time limit at which a task is told to checkpoint and stop.
pub const SIGNAL_BEFORE_LIMIT_S: u32 = 120;

/// Why Slurm could not be used.
#[derive(Debug, thiserror::Error)]
pub enum SlurmError {
    /// `sbatch` is not on the PATH.
    #[error("no `{tool}` on the PATH: install Slurm's client tools (Debian: slurm-client), load the cluster's Slurm module, or run the sweep on this machine with --jobs N (without --slurm); scripts/slurm-local.sh start makes a one-node cluster here")]
    Missing {
        /// The tool.
        tool: &'static str,
    },
    /// `sbatch` refused the script.
    #[error("sbatch refused {}: {message}", script.display())]
    Rejected {
        /// The script.
        script: PathBuf,
        /// What sbatch said.
        message: String,
    },
    /// A file could not be read or written, or a tool not started.
    #[error("{what}: {reason}")]
    Io {
        /// What.
        what: String,
        /// Why.
        reason: String,
    },
}

/// What `--slurm` asks of the job array.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct SlurmOptions {
    /// `--partition`.
    pub partition: Option<String>,
    /// `--time` (Slurm's formats, e.g. `02:00:00` or `1-00:00:00`).
    pub time: Option<String>,
    /// `--cpus-per-task`: the threads each task runs on.
    pub cpus_per_task: usize,
    /// Further `#SBATCH` arguments, as given (`--account=x`, `--mem=4G`).
    pub sbatch_args: Vec<String>,
}

/// One submission.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct Submission {
    /// Slurm's job id of the array.
    pub job_id: String,
    /// The sweep tasks it runs (its array indices).
    pub indices: Vec<usize>,
    /// Seconds since the Unix epoch.
    pub unix_s: f64,
}

/// The job name of a sweep's arrays (the queue is asked by it).
pub fn job_name(m: &Manifest) -> String {
    format!("hopper-dem-{}", m.id)
}

/// Indices as Slurm's array list: `0-3,5,7-9`.
pub fn array_spec(indices: &[usize]) -> String {
    let mut parts = vec![];
    let mut k = 0;
    while k < indices.len() {
        let start = indices[k];
        while k + 1 < indices.len() && indices[k + 1] == indices[k] + 1 {
            k += 1;
        }
        parts.push(if indices[k] == start { start.to_string() } else { format!("{start}-{}", indices[k]) });
        k += 1;
    }
    parts.join(",")
}

fn quote(s: &str) -> String {
    format!("'{}'", s.replace('\'', r"'\''"))
}

/// The job-array script running `indices` of the sweep in `root` with the binary `exe`.
pub fn script(root: &Path, m: &Manifest, indices: &[usize], o: &SlurmOptions, exe: &Path) -> String {
    let logs = root.join("logs");
    let mut s = String::from("#!/bin/bash\n");
    s += &format!("# {}: {}\n", job_name(m), m.study.describe());
    s += &format!("#SBATCH --job-name={}\n", job_name(m));
    s += &format!("#SBATCH --array={}\n", array_spec(indices));
    s += "#SBATCH --requeue\n";
    s += "#SBATCH --open-mode=append\n";
    s += &format!("#SBATCH --output={}/task-%a.out\n", logs.display());
    s += &format!("#SBATCH --error={}/task-%a.err\n", logs.display());
    s += &format!("#SBATCH --cpus-per-task={}\n", o.cpus_per_task.max(1));
    s += &format!("#SBATCH --signal=B:TERM@{SIGNAL_BEFORE_LIMIT_S}\n");
    if let Some(p) = &o.partition {
        s += &format!("#SBATCH --partition={p}\n");
    }
    if let Some(t) = &o.time {
        s += &format!("#SBATCH --time={t}\n");
    }
    for a in &o.sbatch_args {
        s += &format!("#SBATCH {a}\n");
    }
    s += "set -eu\n";
    s += &format!(
        "exec {} sweep run-task {} --index \"$SLURM_ARRAY_TASK_ID\" --threads \"${{SLURM_CPUS_PER_TASK:-1}}\"\n",
        quote(&exe.display().to_string()),
        quote(&root.display().to_string())
    );
    s
}

fn on_path(tool: &str) -> bool {
    std::env::var_os("PATH").is_some_and(|p| std::env::split_paths(&p).any(|d| d.join(tool).is_file()))
}

/// The submissions of the sweep in `root`, oldest first.
pub fn submissions(root: &Path) -> Vec<Submission> {
    std::fs::read(root.join(SUBMISSIONS)).ok().and_then(|b| serde_json::from_slice(&b).ok()).unwrap_or_default()
}

/// Writes the script for `indices` into `root` and returns its path.
pub fn write_script(root: &Path, m: &Manifest, indices: &[usize], o: &SlurmOptions) -> Result<PathBuf, SlurmError> {
    let exe = std::env::current_exe()
        .and_then(std::fs::canonicalize)
        .map_err(|e| SlurmError::Io { what: "the hopper-dem binary's path".into(), reason: e.to_string() })?;
    let p = root.join(SCRIPT);
    let io = |e: &dyn std::fmt::Display| SlurmError::Io { what: p.display().to_string(), reason: e.to_string() };
    std::fs::create_dir_all(root.join("logs")).map_err(|e| io(&e))?;
    crate::output::write_atomic(&p, script(root, m, indices, o, &exe).as_bytes()).map_err(|e| io(&e))?;
    Ok(p)
}

/// Submits the script at `script` (for `indices`) with `sbatch` and records the submission;
/// returns the job id.
pub fn submit(root: &Path, script: &Path, indices: &[usize]) -> Result<String, SlurmError> {
    if !on_path("sbatch") {
        return Err(SlurmError::Missing { tool: "sbatch" });
    }
    let out = Command::new("sbatch")
        .arg("--parsable")
        .arg(script)
        .output()
        .map_err(|e| SlurmError::Io { what: "sbatch".into(), reason: e.to_string() })?;
    if !out.status.success() {
        let message = String::from_utf8_lossy(&out.stderr).trim().to_string();
        return Err(SlurmError::Rejected { script: script.to_path_buf(), message });
    }
    // --parsable prints `<job id>[;<cluster>]`.
    let text = String::from_utf8_lossy(&out.stdout);
    let job_id = text.trim().split(';').next().unwrap_or("").to_string();
    if job_id.is_empty() || !job_id.chars().all(|c| c.is_ascii_digit()) {
        return Err(SlurmError::Rejected {
            script: script.to_path_buf(),
            message: format!("no job id in its answer {:?}", text.trim()),
        });
    }
    let mut subs = submissions(root);
    subs.push(Submission { job_id: job_id.clone(), indices: indices.to_vec(), unix_s: super::sweep::now_unix_s() });
    let p = root.join(SUBMISSIONS);
    let json = serde_json::to_vec_pretty(&subs).unwrap_or_default();
    crate::output::write_atomic(&p, &json)
        .map_err(|e| SlurmError::Io { what: p.display().to_string(), reason: e.to_string() })?;
    Ok(job_id)
}

/// The sweep's tasks in the Slurm queue, by task index: `None` when the sweep was never
/// submitted or `squeue` cannot be asked.
pub fn queue(root: &Path, m: &Manifest) -> Queue {
    if submissions(root).is_empty() || !on_path("squeue") {
        return None;
    }
    let out = Command::new("squeue")
        .args(["-h", "-r", "-n", &job_name(m), "-o", "%i|%T|%R"])
        .output()
        .ok()
        .filter(|o| o.status.success())?;
    let mut q = BTreeMap::new();
    for line in String::from_utf8_lossy(&out.stdout).lines() {
        let mut f = line.splitn(3, '|');
        let (Some(job), Some(state), reason) = (f.next(), f.next(), f.next()) else { continue };
        let Some(index) = job.rsplit_once('_').and_then(|(_, k)| k.parse::<usize>().ok()) else { continue };
        let reason = reason.unwrap_or("").trim_start_matches('(').trim_end_matches(')').to_string();
        q.insert(index, QueueEntry { job: job.to_string(), state: state.to_string(), reason });
    }
    Some(q)
}

/// Waits until no task of the sweep is in the queue, polling every `poll`, and prints the
/// counts whenever they change.
pub fn wait(root: &Path, m: &Manifest, poll: std::time::Duration) -> Result<(), SlurmError> {
    if !on_path("squeue") {
        return Err(SlurmError::Missing { tool: "squeue" });
    }
    let mut last = String::new();
    loop {
        let q = queue(root, m).unwrap_or_default();
        if q.is_empty() {
            return Ok(());
        }
        let running = q.values().filter(|e| e.state != "PENDING").count();
        let line = format!("{}: {} queued, {running} running", job_name(m), q.len() - running);
        if line != last {
            eprintln!("{line}");
            last = line;
        }
        std::thread::sleep(poll);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn array_specs_compress_runs_of_indices() {
        assert_eq!(array_spec(&[0, 1, 2, 3]), "0-3");
        assert_eq!(array_spec(&[0, 2, 3, 4, 7, 9, 10]), "0,2-4,7,9-10");
        assert_eq!(array_spec(&[5]), "5");
        assert_eq!(array_spec(&[]), "");
    }

    #[test]
    fn quoting_survives_spaces_and_quotes() {
        assert_eq!(quote("/a b/c"), "'/a b/c'");
        assert_eq!(quote("it's"), r"'it'\''s'");
    }
}
