//! A comparison on a real Slurm cluster: the one-node cluster of `scripts/slurm-local.sh`
//! (Debian's slurm-wlm and munge, installed by `.ci/run`). Two shapes (spheres on the sphere
//! engine, cubes on the rapier engine) times two seeds of the small hopper at 5% of its charge
//! run as a 4-task job array; one cube task is requeued in the middle of its run (Slurm sends it
//! SIGTERM; it checkpoints and stops) and resumes from its checkpoint. Every summary must equal,
//! figure for figure, the same task run on this machine with `--jobs 2 --threads 1` (both
//! engines are deterministic on one thread, and a resumed run repeats the same steps), and so
//! must the comparison's figures, wall time aside. A rejected submission shows sbatch's message,
//! and a task that fails shows its reason and its log's last lines in `sweep status`.
//!
//! Where the cluster cannot be had (not root, no packages) the test says why and skips; under
//! CI (`CI` set) it fails instead, so CI cannot pass without running it.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::time::{Duration, Instant};

fn repo() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

/// Starts (or finds) the local cluster and returns its SLURM_CONF.
fn cluster() -> Option<String> {
    let o = Command::new("bash").arg(repo().join("scripts/slurm-local.sh")).arg("start").output();
    let why = match &o {
        Ok(o) if o.status.success() => {
            let out = String::from_utf8_lossy(&o.stdout);
            if let Some(c) = out.lines().find_map(|l| l.strip_prefix("SLURM_CONF=")) {
                return Some(c.trim().to_string());
            }
            format!("scripts/slurm-local.sh start printed no SLURM_CONF line: {out}")
        }
        Ok(o) => String::from_utf8_lossy(&o.stderr).trim().to_string(),
        Err(e) => format!("bash: {e}"),
    };
    assert!(std::env::var_os("CI").is_none(), "CI must run the Slurm test, but the local cluster did not start: {why}");
    eprintln!("SKIPPED slurm::: no local Slurm cluster: {why}");
    None
}

fn run(cmd: &str, args: &[&str], conf: &str) -> Output {
    Command::new(cmd).args(args).env("SLURM_CONF", conf).output().unwrap_or_else(|e| panic!("{cmd}: {e}"))
}

fn hopper_dem(args: &[&str], conf: &str) -> Output {
    // `timeout`: a queue that never drains fails the test instead of hanging CI.
    let mut all = vec!["900", env!("CARGO_BIN_EXE_hopper-dem")];
    all.extend_from_slice(args);
    run("timeout", &all, conf)
}

fn text(o: &Output) -> String {
    format!("{}{}", String::from_utf8_lossy(&o.stdout), String::from_utf8_lossy(&o.stderr))
}

fn json(p: &Path) -> serde_json::Value {
    serde_json::from_slice(&std::fs::read(p).unwrap_or_else(|e| panic!("{}: {e}", p.display())))
        .unwrap_or_else(|e| panic!("{}: {e}", p.display()))
}

/// The small hopper with a checkpoint every 0.05 s of simulated time, so a task has one to
/// resume from early in its run.
fn scene(root: &Path) -> String {
    let text = std::fs::read_to_string(repo().join("tests/scenes/good/hopper-small.ron")).unwrap();
    let text = text.replace("output: (every: 0.01),", "output: (every: 0.01, checkpoint_every: 0.05),");
    assert!(text.contains("checkpoint_every"), "hopper-small.ron's output line changed");
    std::fs::create_dir_all(root).unwrap();
    let p = root.join("hopper-small-checkpointed.ron");
    std::fs::write(&p, text).unwrap();
    p.display().to_string()
}

const COMPARE: [&str; 7] = ["--shapes", "sphere,cube", "--seeds", "2", "--mass-scale", "0.05", "--out"];

/// Waits for task `index` to be running with a checkpoint written, requeues it, and makes it
/// eligible again at once (Slurm holds a requeued job back for two minutes).
fn requeue_mid_run(dir: &Path, job: &str, index: usize, task_dir: &Path, conf: &str) {
    let id = format!("{job}_{index}");
    let start = Instant::now();
    loop {
        assert!(!task_dir.join("summary.json").exists(), "task {index} finished before it could be requeued");
        assert!(start.elapsed() < Duration::from_secs(300), "task {index} wrote no checkpoint in 300 s");
        let has_checkpoint = std::fs::read_dir(task_dir.join("checkpoints"))
            .map(|d| d.flatten().any(|e| e.path().extension().is_some_and(|x| x == "ckpt")))
            .unwrap_or(false);
        let state = run("squeue", &["-h", "-j", &id, "-o", "%T"], conf);
        if has_checkpoint && String::from_utf8_lossy(&state.stdout).trim() == "RUNNING" {
            break;
        }
        std::thread::sleep(Duration::from_millis(100));
    }
    let o = run("scontrol", &["requeue", &id], conf);
    assert!(o.status.success(), "scontrol requeue {id}: {}", text(&o));
    let start = Instant::now();
    loop {
        let o = run("scontrol", &["update", &format!("JobId={id}"), "StartTime=now"], conf);
        if o.status.success() {
            break;
        }
        assert!(start.elapsed() < Duration::from_secs(60), "scontrol update {id} StartTime=now: {}", text(&o));
        std::thread::sleep(Duration::from_millis(200));
    }
    eprintln!("requeued {id} in {}", dir.display());
}

/// A summary with what depends on the machine and the attempt (wall time, speed, the
/// checkpoint it resumed from) taken out.
fn physics(mut v: serde_json::Value) -> serde_json::Value {
    for k in ["wall_time", "particle_steps_per_second", "resumed_from"] {
        v.as_object_mut().expect("a summary object").remove(k);
    }
    v
}

#[test]
fn a_compare_on_slurm_requeued_mid_run_equals_the_local_one() {
    let Some(conf) = cluster() else { return };
    let root = Path::new(env!("CARGO_TARGET_TMPDIR")).join("slurm-compare");
    let _ = std::fs::remove_dir_all(&root);
    let scene = scene(&root);
    let (on_slurm, here) = (root.join("slurm"), root.join("local"));
    let d = on_slurm.display().to_string();

    // A rejected submission shows sbatch's own message.
    let o = hopper_dem(
        &[&["compare", &scene][..], &COMPARE, &[&d, "--slurm", "--partition", "no-such-partition"]].concat(),
        &conf,
    );
    assert!(!o.status.success());
    assert!(text(&o).contains("sbatch refused") && text(&o).contains("partition"), "{}", text(&o));

    let o = hopper_dem(&[&["compare", &scene][..], &COMPARE, &[&d, "--slurm", "--cpus-per-task", "1"]].concat(), &conf);
    assert!(o.status.success(), "{}", text(&o));
    let out = String::from_utf8_lossy(&o.stdout);
    let job = out
        .lines()
        .find_map(|l| l.strip_prefix("submitted job ").and_then(|r| r.split(':').next()))
        .unwrap_or_else(|| panic!("no job id in {out}"))
        .to_string();
    let m = json(&on_slurm.join("sweep.json"));
    let tasks: Vec<PathBuf> =
        m["tasks"].as_array().unwrap().iter().map(|t| PathBuf::from(t["dir"].as_str().unwrap())).collect();
    assert_eq!(tasks.len(), 4);
    // Task 2 is cubes on rapier, seed 3: the longest run.
    requeue_mid_run(&on_slurm, &job, 2, &on_slurm.join(&tasks[2]), &conf);

    let o = hopper_dem(&["sweep", "collect", &d, "--wait"], &conf);
    assert!(o.status.success(), "{}", text(&o));
    let st = hopper_dem(&["sweep", "status", &d, "--json"], &conf);
    let st: serde_json::Value = serde_json::from_slice(&st.stdout).unwrap();
    for t in st["tasks"].as_array().unwrap() {
        assert_eq!(t["status"]["state"], "finished", "{t}");
    }
    // The requeued task stopped on SIGTERM with a checkpoint, then resumed from one.
    let rec = json(&on_slurm.join(&tasks[2]).join("task.json"));
    let attempts = rec["attempts"].as_array().unwrap();
    assert!(attempts.len() >= 2, "{rec}");
    assert_eq!(attempts[0]["ended"]["kind"], "interrupted", "{rec}");
    assert_eq!(attempts[0]["slurm_job"], format!("{job}_2"), "{rec}");
    let last = attempts.last().unwrap();
    assert_eq!(last["ended"]["kind"], "finished", "{rec}");
    assert!(last["ended"]["resumed_from"].as_str().is_some_and(|c| c.ends_with(".ckpt")), "{rec}");
    assert!(json(&on_slurm.join(&tasks[2]).join("summary.json"))["resumed_from"].is_string());

    // The same comparison on this machine, one thread per run.
    let h = here.display().to_string();
    let o = hopper_dem(&[&["compare", &scene][..], &COMPARE, &[&h, "--jobs", "2", "--threads", "1"]].concat(), &conf);
    assert!(o.status.success(), "{}", text(&o));
    for t in &tasks {
        let (a, b) = (json(&on_slurm.join(t).join("summary.json")), json(&here.join(t).join("summary.json")));
        assert_eq!(physics(a), physics(b), "{}", t.display());
    }
    let (a, b) = (json(&on_slurm.join("compare.json")), json(&here.join("compare.json")));
    for (ra, rb) in a.as_array().unwrap().iter().zip(b.as_array().unwrap()) {
        for (fa, fb) in ra["figures"].as_array().unwrap().iter().zip(rb["figures"].as_array().unwrap()) {
            if fa["figure"] != "wall time" {
                assert_eq!(fa, fb, "{}", ra["variant"]);
            }
        }
    }

    // A task that fails: its scene broken before submission; the status gives the reason and
    // the last lines of its log.
    let broken = root.join("broken");
    let b = broken.display().to_string();
    let args =
        ["compare", &scene, "--shapes", "sphere", "--seeds", "1", "--mass-scale", "0.05", "--out", &b, "--slurm"];
    assert!(hopper_dem(&[&args[..], &["--dry-run"]].concat(), &conf).status.success());
    let bm = json(&broken.join("sweep.json"));
    std::fs::write(broken.join(bm["tasks"][0]["dir"].as_str().unwrap()).join("scene.ron"), "Scene(").unwrap();
    assert!(hopper_dem(&args, &conf).status.success());
    let o = hopper_dem(&["sweep", "collect", &b, "--wait"], &conf);
    assert!(!o.status.success() && text(&o).contains("no task has finished yet"), "{}", text(&o));
    let st = hopper_dem(&["sweep", "status", &b, "--json"], &conf);
    let st: serde_json::Value = serde_json::from_slice(&st.stdout).unwrap();
    let s0 = &st["tasks"][0]["status"];
    assert_eq!(s0["state"], "failed", "{st}");
    let tail: Vec<&str> = s0["log_tail"].as_array().unwrap().iter().filter_map(|l| l.as_str()).collect();
    assert!(tail.iter().any(|l| l.contains("does not parse")), "{st}");
}
