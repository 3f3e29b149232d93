//! Sweep folders without a cluster: what `compare --slurm --dry-run` writes (the manifest, each
//! task's scene, the job-array script), the refusal of a folder that holds another sweep, the
//! error when `sbatch` is missing, and how `sweep status` and `sweep run-task` treat a task whose
//! scene is broken. Nothing here simulates more than a failed start.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn hopper_dem(args: &[&str], path_env: Option<&str>) -> Output {
    let mut c = Command::new(env!("CARGO_BIN_EXE_hopper-dem"));
    c.args(args);
    if let Some(p) = path_env {
        c.env("PATH", p);
    }
    c.output().expect("hopper-dem starts")
}

fn text(o: &Output) -> String {
    format!("{}{}", String::from_utf8_lossy(&o.stdout), String::from_utf8_lossy(&o.stderr))
}

fn scene() -> String {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/scenes/good/hopper-small.ron").display().to_string()
}

fn fresh(name: &str) -> PathBuf {
    let d = Path::new(env!("CARGO_TARGET_TMPDIR")).join(name);
    let _ = std::fs::remove_dir_all(&d);
    d
}

fn dry_run(dir: &Path, seeds: &str) -> Output {
    let d = dir.display().to_string();
    let args = ["compare", &scene(), "--shapes", "sphere,cube", "--seeds", seeds, "--mass-scale", "0.05"];
    let slurm = ["--out", &d, "--slurm", "--dry-run", "--cpus-per-task", "2", "--time", "01:00:00"];
    hopper_dem(&[&args[..], &slurm[..]].concat(), None)
}

#[test]
fn a_dry_run_writes_the_manifest_every_task_scene_and_the_array_script() {
    let dir = fresh("sweep-dry-run");
    let o = dry_run(&dir, "2");
    assert!(o.status.success(), "{}", text(&o));
    let m: serde_json::Value = serde_json::from_slice(&std::fs::read(dir.join("sweep.json")).unwrap()).unwrap();
    assert_eq!(m["format"], "hopper-dem sweep");
    assert_eq!(m["study"]["kind"], "compare");
    let tasks = m["tasks"].as_array().unwrap();
    let labels: Vec<&str> = tasks.iter().map(|t| t["label"].as_str().unwrap()).collect();
    assert_eq!(labels, ["sphere@sphere seed 3", "sphere@sphere seed 4", "cube@rapier seed 3", "cube@rapier seed 4"]);
    // Each task's scene is complete: its seed and engine are the task's.
    for (t, (seed, engine)) in tasks.iter().zip([(3, "Sphere"), (4, "Sphere"), (3, "Rapier"), (4, "Rapier")]) {
        let ron = std::fs::read_to_string(dir.join(t["dir"].as_str().unwrap()).join("scene.ron")).unwrap();
        assert!(ron.contains(&format!("seed: {seed},")), "{ron}");
        assert!(ron.contains(&format!("engine: {engine},")), "{ron}");
    }
    let script = std::fs::read_to_string(dir.join("sweep.sbatch")).unwrap();
    for line in [
        "#SBATCH --array=0-3",
        "#SBATCH --requeue",
        "#SBATCH --cpus-per-task=2",
        "#SBATCH --time=01:00:00",
        "#SBATCH --signal=B:TERM@120",
        "#SBATCH --open-mode=append",
        &format!("#SBATCH --job-name=hopper-dem-{}", m["id"].as_str().unwrap()),
    ] {
        assert!(script.contains(line), "no {line:?} in\n{script}");
    }
    assert!(script.contains("sweep run-task") && script.contains("--index \"$SLURM_ARRAY_TASK_ID\""), "{script}");
    assert!(!dir.join("slurm.json").exists(), "a dry run submits nothing");
    // Status: four tasks, none started.
    let o = hopper_dem(&["sweep", "status", &dir.display().to_string()], None);
    assert!(o.status.success(), "{}", text(&o));
    assert!(text(&o).contains("4 missing"), "{}", text(&o));
    // The same command again keeps the folder (same sweep id).
    let o = dry_run(&dir, "2");
    assert!(o.status.success(), "{}", text(&o));
}

#[test]
fn a_folder_holding_another_sweep_is_refused_and_a_missing_sbatch_is_named() {
    let dir = fresh("sweep-another");
    assert!(dry_run(&dir, "2").status.success());
    let o = dry_run(&dir, "3");
    assert!(!o.status.success());
    let t = text(&o);
    assert!(t.contains("holds another sweep") && t.contains("another --out"), "{t}");
    // Submitting with no sbatch on the PATH says so and what to do instead.
    let d = dir.display().to_string();
    let o = hopper_dem(
        &[
            "compare",
            &scene(),
            "--shapes",
            "sphere,cube",
            "--seeds",
            "2",
            "--mass-scale",
            "0.05",
            "--out",
            &d,
            "--slurm",
        ],
        Some(""),
    );
    assert!(!o.status.success());
    let t = text(&o);
    assert!(t.contains("no `sbatch` on the PATH") && t.contains("--jobs"), "{t}");
    // A folder that is not a sweep.
    let o = hopper_dem(&["sweep", "status", &fresh("sweep-none").display().to_string()], None);
    assert!(!o.status.success());
    assert!(text(&o).contains("not a sweep folder"), "{}", text(&o));
}

#[test]
fn a_task_whose_scene_is_broken_fails_with_its_reason_in_the_status() {
    let dir = fresh("sweep-broken-task");
    assert!(dry_run(&dir, "1").status.success());
    let m: serde_json::Value = serde_json::from_slice(&std::fs::read(dir.join("sweep.json")).unwrap()).unwrap();
    let task0 = dir.join(m["tasks"][0]["dir"].as_str().unwrap());
    std::fs::write(task0.join("scene.ron"), "Scene(name: ").unwrap();
    let d = dir.display().to_string();
    let o = hopper_dem(&["sweep", "run-task", &d, "--index", "0", "--threads", "1"], None);
    assert!(!o.status.success());
    assert!(text(&o).contains("scene.ron: does not parse"), "{}", text(&o));
    let o = hopper_dem(&["sweep", "status", &d, "--json"], None);
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap_or_else(|e| panic!("{e}: {}", text(&o)));
    assert_eq!(v["tasks"][0]["status"]["state"], "failed", "{v}");
    assert!(v["tasks"][0]["status"]["message"].as_str().unwrap().contains("does not parse"), "{v}");
    assert_eq!(v["tasks"][1]["status"]["state"], "missing", "{v}");
    // An index past the end is named with the range.
    let o = hopper_dem(&["sweep", "run-task", &d, "--index", "9"], None);
    assert!(text(&o).contains("no task 9; the sweep has tasks 0 to 1"), "{}", text(&o));
    // Collecting with nothing finished says so.
    let o = hopper_dem(&["sweep", "collect", &d], None);
    assert!(!o.status.success());
    assert!(text(&o).contains("no task has finished yet"), "{}", text(&o));
}
