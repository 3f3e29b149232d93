//! Checkpoints and resume: a run stopped and resumed (in process, or killed with SIGKILL, or
//! interrupted with SIGINT) ends as the uninterrupted run does; bad checkpoint files are
//! refused with the reason and the older good one offered.

use hopper_dem::run::{checkpoint, resume, run, Outcome, RunError, RunOptions};
use hopper_dem::scene::{self, Scene};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

fn good(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/scenes/good").join(name)
}

fn load(name: &str) -> Scene {
    scene::load(&good(name)).unwrap_or_else(|e| panic!("{e}"))
}

fn fresh_dir(name: &str) -> PathBuf {
    let d = Path::new(env!("CARGO_TARGET_TMPDIR")).join(name);
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn opts(dir: Option<&Path>, every: Option<f64>, stop_at: Option<f64>) -> RunOptions {
    RunOptions {
        quiet: true,
        run_dir: dir.map(Path::to_path_buf),
        checkpoint_every_s: every,
        stop_at_s: stop_at,
        ..Default::default()
    }
}

/// On one thread, as the bit-identity claim is made.
fn one_thread<T: Send>(f: impl FnOnce() -> T + Send) -> T {
    rayon::ThreadPoolBuilder::new().num_threads(1).build().unwrap().install(f)
}

/// Resumes from the newest checkpoint of `dir`, with the scene the checkpoint holds.
fn resume_latest(dir: &Path, stop_at: Option<f64>) -> Result<Outcome, RunError> {
    let (c, from) = checkpoint::load_latest(dir).unwrap_or_else(|e| panic!("{e}"));
    let file = scene::ron_options().from_str(&c.scene_ron).expect("the checkpoint's scene parses");
    let s = scene::from_file(&c.scene_path, file).unwrap_or_else(|e| panic!("{e}"));
    one_thread(|| resume(&s, c, from, &opts(Some(dir), None, stop_at)).map(|(o, _)| o))
}

fn expect_interrupted(r: Result<Outcome, RunError>) -> PathBuf {
    match r {
        Err(RunError::Interrupted { checkpoint: Some(p), .. }) => p,
        Err(e) => panic!("expected an interruption, got {e}"),
        Ok(_) => panic!("expected an interruption, the run finished"),
    }
}

/// Everything the two runs produced, as text (f64 written shortest-exact, so equal text is
/// equal bits), wall-clock figures aside.
fn fingerprint(o: &Outcome) -> String {
    let mut s = o.summary.clone();
    s.wall_time = 0.0;
    s.particle_steps_per_second = 0.0;
    s.resumed_from = None;
    format!(
        "{}\n{}\n{}",
        serde_json::to_string(&s).unwrap(),
        serde_json::to_string(&o.samples).unwrap(),
        serde_json::to_string(&o.frame).unwrap()
    )
}

#[test]
fn sphere_hopper_resumed_twice_ends_bit_identical_to_the_straight_run() {
    let s = load("hopper-small.ron");
    let straight = one_thread(|| run(&s, &opts(None, None, None))).unwrap_or_else(|e| panic!("{e}"));
    let dir = fresh_dir("ckpt-sphere-hopper");
    // Stop in the pour, then in the discharge (the gate opens at about 1.36 s), then finish.
    let first = expect_interrupted(one_thread(|| run(&s, &opts(Some(&dir), Some(0.25), Some(0.6)))));
    assert!(first.exists());
    expect_interrupted(resume_latest(&dir, Some(1.5)));
    let resumed = resume_latest(&dir, None).unwrap_or_else(|e| panic!("{e}"));
    assert!(resumed.summary.resumed_from.is_some());
    assert_eq!(fingerprint(&straight), fingerprint(&resumed));
    assert!(straight.summary.mass_balance.discharged > 2000, "{:?}", straight.summary.mass_balance);
    // Checkpoints every 0.25 s over 1.8 s: only the newest two are kept.
    assert_eq!(checkpoint::list(&dir).len(), checkpoint::KEEP);
}

/// Scene `name` run straight, and run again into folder `dir` until interrupted at `stop_at_s`
/// (s simulated) and resumed from its newest checkpoint, both on one thread.
fn straight_and_resumed(name: &str, dir: &str, stop_at_s: f64) -> (Outcome, Outcome) {
    let s = load(name);
    let straight = one_thread(|| run(&s, &opts(None, None, None))).unwrap_or_else(|e| panic!("{e}"));
    let dir = fresh_dir(dir);
    expect_interrupted(one_thread(|| run(&s, &opts(Some(&dir), None, Some(stop_at_s)))));
    let resumed = resume_latest(&dir, None).unwrap_or_else(|e| panic!("{e}"));
    (straight, resumed)
}

#[test]
fn rapier_bed_resumed_ends_bit_identical_to_the_straight_run() {
    let (straight, resumed) = straight_and_resumed("small-bed-hulls.ron", "ckpt-rapier-bed", 0.02);
    assert!(straight.frame.len() > 100);
    assert_eq!(fingerprint(&straight), fingerprint(&resumed));
}

/// The DEM law on rapier (issue #15): the snapshot holds the manifolds of the hull pairs and
/// hull-wall pairs and every contact's springs, so a resumed run is the straight run.
#[test]
fn rapier_dem_bed_resumed_ends_bit_identical_to_the_straight_run() {
    let (straight, resumed) = straight_and_resumed("small-bed-hulls-dem.ron", "ckpt-rapier-dem-bed", 0.01);
    assert!(straight.frame.len() > 100);
    assert_eq!(fingerprint(&straight), fingerprint(&resumed));
}

/// Sphere fines and hulls: the springs of the pairs with a ball are saved by the lists' ids
/// and taken back into lists built afresh, so a run stopped while balls rest on hulls (after
/// the pour, 0.08 s) goes on as the straight run.
#[test]
fn rapier_dem_balls_on_hulls_resumed_end_bit_identical_to_the_straight_run() {
    let (straight, resumed) = straight_and_resumed("small-pour-mixed-dem.ron", "ckpt-rapier-dem-mixed", 0.08);
    assert_eq!(straight.frame.len(), 264);
    assert_eq!(fingerprint(&straight), fingerprint(&resumed));
}

/// The particles held by the newest checkpoint of `dir`, as text (equal text is equal bits).
fn checkpoint_frame(s: &Scene, dir: &Path) -> String {
    let (c, _) = checkpoint::load_latest(dir).unwrap_or_else(|e| panic!("{e}"));
    let mut engine = hopper_dem::engine::build(s).unwrap_or_else(|e| panic!("{e}"));
    engine.restore(&c.engine_state).unwrap_or_else(|e| panic!("{e}"));
    let mut f = hopper_dem::engine::Frame::default();
    engine.frame(&mut f);
    assert!(f.len() > 100, "{} particles", f.len());
    format!("t = {} step {}\n{}", c.time_s, c.steps, serde_json::to_string(&f).unwrap())
}

/// The DEM law on rapier resumed in the middle of a pour, before the first contact: the
/// contacts found after the restore are summed in handle order, not in the order the restored
/// broad phase finds them, so the run goes on bit for bit (0.12 s later, well into the heap's
/// collisions, where a last-bit difference has grown to the third digit).
#[test]
fn rapier_dem_pour_resumed_before_the_first_contact_goes_on_bit_identical() {
    let base = load("hopper-small.ron");
    let cubes = hopper_dem::study::compare::Variant {
        label: "cube@rapier".into(),
        shapes: vec![("*".into(), "cube".into())],
        engine: hopper_dem::scene::schema::EngineChoice::Rapier,
    };
    let shapes = fresh_dir("ckpt-rapier-pour-shapes");
    let s = hopper_dem::study::compare::variant_scene(&base, &cubes, &shapes, 0.05).unwrap_or_else(|e| panic!("{e}"));
    let (a, b) = (fresh_dir("ckpt-rapier-pour-straight"), fresh_dir("ckpt-rapier-pour-resumed"));
    expect_interrupted(one_thread(|| run(&s, &opts(Some(&a), None, Some(0.15)))));
    expect_interrupted(one_thread(|| run(&s, &opts(Some(&b), None, Some(0.03)))));
    expect_interrupted(resume_latest(&b, Some(0.15)));
    assert_eq!(checkpoint_frame(&s, &a), checkpoint_frame(&s, &b));
}

/// Spheres on the rapier engine's DEM law resumed in the middle of the pour, with balls on the
/// heap: the balls' springs live in their Verlet lists, go into the snapshot by the pairs' ids
/// and come back into lists built afresh, so the run goes on bit for bit (0.1 s of heap
/// collisions later, where a lost spring would show in every digit).
#[test]
fn rapier_dem_spheres_resumed_on_the_heap_go_on_bit_identical() {
    let base = load("hopper-small.ron");
    let spheres = hopper_dem::study::compare::Variant {
        label: "sphere@rapier".into(),
        shapes: vec![],
        engine: hopper_dem::scene::schema::EngineChoice::Rapier,
    };
    let shapes = fresh_dir("ckpt-rapier-balls-shapes");
    let s = hopper_dem::study::compare::variant_scene(&base, &spheres, &shapes, 1.0).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(s.engine, hopper_dem::scene::EngineKind::Rapier);
    let (a, b) = (fresh_dir("ckpt-rapier-balls-straight"), fresh_dir("ckpt-rapier-balls-resumed"));
    expect_interrupted(one_thread(|| run(&s, &opts(Some(&a), None, Some(0.4)))));
    expect_interrupted(one_thread(|| run(&s, &opts(Some(&b), None, Some(0.3)))));
    // The checkpoint holds touching ball pairs, so their springs are what the resume carries.
    let (c, _) = checkpoint::load_latest(&b).unwrap_or_else(|e| panic!("{e}"));
    let mut engine = hopper_dem::engine::rapier::dem::DemEngine::new(&s).unwrap_or_else(|e| panic!("{e}"));
    hopper_dem::engine::Engine::restore(&mut engine, &c.engine_state).unwrap_or_else(|e| panic!("{e}"));
    let touching = engine.contact_count();
    assert!(touching > 50, "{touching} ball pairs with springs at t = {}", c.time_s);
    expect_interrupted(resume_latest(&b, Some(0.4)));
    assert_eq!(checkpoint_frame(&s, &a), checkpoint_frame(&s, &b));
}

#[test]
fn bad_checkpoints_are_refused_with_the_reason_and_the_older_one_offered() {
    let s = load("small-bed.ron");
    let dir = fresh_dir("ckpt-bad");
    let straight = one_thread(|| run(&s, &opts(None, None, None))).unwrap_or_else(|e| panic!("{e}"));
    expect_interrupted(one_thread(|| run(&s, &opts(Some(&dir), Some(0.01), Some(0.035)))));
    let files = checkpoint::list(&dir);
    assert_eq!(files.len(), 2, "{files:?}");
    let (newest, older) = (&files[0], &files[1]);
    let whole = std::fs::read(newest).unwrap();
    let refused = |bytes: &[u8], why: &str| {
        std::fs::write(newest, bytes).unwrap();
        let msg = checkpoint::load_latest(&dir).map(|_| ()).expect_err("refused").to_string();
        assert!(msg.contains(why), "{msg}");
        assert!(msg.contains(&newest.display().to_string()), "names the file: {msg}");
        assert!(msg.contains(&format!("--checkpoint {}", older.display())), "offers the older one: {msg}");
    };
    refused(&whole[..whole.len() / 2], "truncated");
    let mut flipped = whole.clone();
    let k = flipped.len() - 100;
    flipped[k] ^= 0x5a;
    refused(&flipped, "checksum");
    let mut future = whole.clone();
    future[8..12].copy_from_slice(&(checkpoint::FORMAT_VERSION + 1).to_le_bytes());
    refused(&future, "format version");
    refused(b"{\"not\": \"a checkpoint\"}", "not a hopper-dem checkpoint");
    // The offered older checkpoint resumes and ends as the straight run does.
    std::fs::remove_file(newest).unwrap();
    let resumed = resume_latest(&dir, None).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(fingerprint(&straight), fingerprint(&resumed));
}

#[test]
fn a_run_checkpoints_by_wall_time_unasked_and_the_checkpoints_resume_to_the_same_end() {
    let s = load("small-bed.ron");
    let straight = one_thread(|| run(&s, &opts(None, None, None))).unwrap_or_else(|e| panic!("{e}"));
    // The library's default, as `run` uses it: a run shorter than 10 minutes writes none.
    let dir = fresh_dir("ckpt-wall-default");
    one_thread(|| run(&s, &opts(Some(&dir), None, None))).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(RunOptions::default().checkpoint_wall_s, Some(hopper_dem::run::AUTO_CHECKPOINT_WALL_S));
    assert!(checkpoint::list(&dir).is_empty());
    // Every 20 ms of wall time (the run takes about 0.3 s): checkpoints without any asked for in
    // the scene or the options, and writing them changes nothing.
    let dir = fresh_dir("ckpt-wall");
    let o = RunOptions { checkpoint_wall_s: Some(0.02), ..opts(Some(&dir), None, None) };
    let with = one_thread(|| run(&s, &o)).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(fingerprint(&straight), fingerprint(&with));
    assert_eq!(checkpoint::list(&dir).len(), checkpoint::KEEP);
    let resumed = resume_latest(&dir, None).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(fingerprint(&straight), fingerprint(&resumed));
    // Off: none.
    let dir = fresh_dir("ckpt-wall-off");
    let o = RunOptions { checkpoint_wall_s: None, ..opts(Some(&dir), None, None) };
    one_thread(|| run(&s, &o)).unwrap_or_else(|e| panic!("{e}"));
    assert!(checkpoint::list(&dir).is_empty());
}

fn exe() -> Command {
    Command::new(env!("CARGO_BIN_EXE_hopper-dem"))
}

/// Waits until `dir` holds a checkpoint at or past `t_s` of simulated time.
fn wait_for_checkpoint(dir: &Path, t_s: f64, child: &mut std::process::Child) {
    let start = Instant::now();
    loop {
        let t = checkpoint::list(dir).first().and_then(|p| checkpoint::load(p).ok()).map_or(-1.0, |c| c.time_s);
        if t >= t_s {
            return;
        }
        if let Some(st) = child.try_wait().unwrap() {
            panic!("the run ended ({st}) before a checkpoint at {t_s} s");
        }
        assert!(start.elapsed() < Duration::from_secs(300), "no checkpoint at {t_s} s after 300 s");
        std::thread::sleep(Duration::from_millis(50));
    }
}

fn summary(dir: &Path) -> serde_json::Value {
    serde_json::from_slice(&std::fs::read(dir.join("summary.json")).expect("summary.json")).unwrap()
}

#[test]
fn a_run_killed_with_sigkill_resumes_and_keeps_the_mass_balance() {
    let dir = fresh_dir("ckpt-sigkill");
    let scene = good("hopper-small.ron");
    let mut child = exe()
        .args(["run", scene.to_str().unwrap(), "--quiet", "--threads", "1", "--checkpoint-every", "0.1", "--out"])
        .arg(&dir)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    wait_for_checkpoint(&dir, 0.5, &mut child);
    child.kill().unwrap(); // SIGKILL
    child.wait().unwrap();
    assert!(!dir.join("summary.json").exists());
    // A second `run` into the same folder refuses to overwrite the checkpoints.
    let again = exe().args(["run", scene.to_str().unwrap(), "--quiet", "--out"]).arg(&dir).output().unwrap();
    assert!(!again.status.success());
    assert!(String::from_utf8_lossy(&again.stderr).contains("hopper-dem resume"));
    let out = exe().args(["resume", "--quiet", "--threads", "1"]).arg(&dir).output().unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let m = &summary(&dir)["mass_balance"];
    let s = scene::load(&scene).unwrap();
    let total: u64 = s.classes.iter().map(|c| c.fill_count).sum();
    assert_eq!(m["inserted"], total, "{m}");
    assert_eq!(m["discharged"], total, "{m}");
    assert_eq!(m["in_bin"], 0, "{m}");
    assert_eq!(m["escaped"], 0, "{m}");
    let (ins, out_kg) = (m["inserted_kg"].as_f64().unwrap(), m["discharged_kg"].as_f64().unwrap());
    assert!((ins - out_kg).abs() <= 1e-12 * ins, "{m}");
}

fn sigint(child: &std::process::Child) {
    let st = Command::new("kill").args(["-INT", &child.id().to_string()]).status().unwrap();
    assert!(st.success());
}

#[test]
fn sigint_writes_a_checkpoint_and_says_how_to_resume_and_a_second_one_exits_at_once() {
    let dir = fresh_dir("ckpt-sigint");
    let scene = good("hopper-small.ron");
    let spawn = |every: &str| {
        exe()
            .args(["run", scene.to_str().unwrap(), "--quiet", "--fresh", "--threads", "1", "--checkpoint-every", every])
            .arg("--out")
            .arg(&dir)
            .stdout(Stdio::null())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap()
    };
    // One interrupt: a checkpoint at the next step, exit 130 with the resume command.
    let mut child = spawn("0.2");
    wait_for_checkpoint(&dir, 0.2, &mut child);
    sigint(&child);
    let out = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(130), "{err}");
    assert!(err.contains(&format!("hopper-dem resume {}", dir.display())), "{err}");
    let (c, _) = checkpoint::load_latest(&dir).unwrap_or_else(|e| panic!("{e}"));
    // The resumed run goes on from there (stopped again shortly after, to keep the test short),
    // checkpointing as often as its own --checkpoint-every says: the two checkpoints kept are
    // both newer than the one it resumed from.
    let stop = format!("{}", c.time_s + 0.05);
    let args = ["resume", "--quiet", "--stop-at", &stop, "--checkpoint-every", "0.01"];
    let out = exe().args(args).arg(&dir).output().unwrap();
    assert_eq!(out.status.code(), Some(130), "{}", String::from_utf8_lossy(&out.stderr));
    let kept = checkpoint::list(&dir);
    assert_eq!(kept.len(), checkpoint::KEEP, "{kept:?}");
    for p in &kept {
        let t = checkpoint::load(p).unwrap().time_s;
        assert!(t > c.time_s, "{}: t = {t} s, resumed from {} s", p.display(), c.time_s);
    }
    // Two interrupts at once: exit now; every checkpoint left is whole. (The old checkpoints
    // go first, so that the wait below sees this run's own.)
    std::fs::remove_dir_all(dir.join(checkpoint::SUBDIR)).unwrap();
    let mut child = spawn("0.05");
    wait_for_checkpoint(&dir, 0.1, &mut child);
    sigint(&child);
    sigint(&child);
    let out = child.wait_with_output().unwrap();
    assert_eq!(out.status.code(), Some(130));
    let files = checkpoint::list(&dir);
    assert!(!files.is_empty());
    for f in files {
        checkpoint::load(&f).unwrap_or_else(|e| panic!("{}: {e}", f.display()));
    }
}
