//! Bad input beyond the scene validator: an output folder that cannot be written, a
//! checkpoint folder that cannot be written mid-run, a write that fails half-way (a full disk).
//! Each gives a clear error that names the path, and leaves no partial file behind.

use std::path::Path;
use std::process::Command;

fn exe() -> Command {
    Command::new(env!("CARGO_BIN_EXE_hopper-dem"))
}

fn minimal() -> String {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/scenes/good/minimal.ron").display().to_string()
}

#[test]
fn an_output_folder_that_cannot_be_created_is_named_with_the_reason() {
    // A folder under a regular file cannot exist.
    let file = Path::new(env!("CARGO_TARGET_TMPDIR")).join("not-a-folder");
    std::fs::write(&file, b"x").unwrap();
    let out = file.join("run");
    let o = exe().args(["run", &minimal(), "--quiet", "--out"]).arg(&out).output().unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.contains(&out.display().to_string()) && err.contains("cannot write"), "{err}");
    assert!(!err.contains("panicked"), "{err}");
}

#[test]
fn a_checkpoint_that_cannot_be_written_stops_the_run_with_the_path() {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join("ckpt-blocked");
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    // `checkpoints` is a file, so the folder cannot be made.
    std::fs::write(dir.join("checkpoints"), b"in the way").unwrap();
    let o =
        exe().args(["run", &minimal(), "--quiet", "--checkpoint-every", "0.002", "--out"]).arg(&dir).output().unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.contains(&dir.join("checkpoints").display().to_string()) && err.contains("cannot write"), "{err}");
    assert!(!dir.join("summary.json").exists(), "a failed run must not leave a summary");
}

#[test]
fn a_write_that_fails_half_way_leaves_no_file_under_either_name() {
    use std::io::Write;
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join("write-fails");
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let (tmp, path) = (dir.join("summary.json.tmp"), dir.join("summary.json"));
    let r = hopper_dem::output::write_via(&tmp, &path, |w| {
        w.write_all(b"{\"half\": ")?;
        Err(std::io::Error::new(std::io::ErrorKind::StorageFull, "No space left on device"))
    });
    assert_eq!(r.unwrap_err().kind(), std::io::ErrorKind::StorageFull);
    assert!(!tmp.exists() && !path.exists());
    // A whole write lands under the final name only.
    hopper_dem::output::write_via(&tmp, &path, |w| w.write_all(b"{}")).unwrap();
    assert!(!tmp.exists());
    assert_eq!(std::fs::read(&path).unwrap(), b"{}");
}

/// A reader that closes the pipe early (`hopper-dem check ... | head`) ends the process as
/// other tools end, by SIGPIPE, without a panic and its backtrace on stderr.
#[test]
#[cfg(all(target_os = "linux", target_env = "gnu"))]
fn a_closed_output_pipe_ends_the_process_without_a_panic() {
    use std::os::unix::process::ExitStatusExt;
    let mut child = exe()
        .args(["check", &minimal()])
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    // Closed before the child can have written: its first print meets a closed pipe.
    drop(child.stdout.take());
    let o = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!err.contains("panicked"), "{err}");
    assert_eq!(o.status.signal(), Some(libc::SIGPIPE), "{:?}: {err}", o.status);
}
