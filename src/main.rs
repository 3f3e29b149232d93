//! The `hopper-dem` binary: the command line ([`cli`]) over the `hopper_dem` library.

mod cli;

fn main() -> std::process::ExitCode {
    fixed_mmap_threshold();
    quiet_on_closed_pipe();
    cli::main()
}

/// Ends the process quietly, as other command-line tools do, when what reads its output
/// closes the pipe (`hopper-dem run ... | head`): Rust ignores SIGPIPE, so a print to a closed
/// pipe panicked with a backtrace. Output files are written before the report is printed, and
/// the process writes to no other pipe or socket, so no work is lost.
fn quiet_on_closed_pipe() {
    #[cfg(all(target_os = "linux", target_env = "gnu"))]
    // SAFETY: sets one signal's disposition to its default; called first in main, before any
    // other thread exists.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
}

/// Makes glibc serve every allocation of 128 KiB or more from its own mapping, returned to the
/// system when freed. By default glibc raises that threshold to the size of each large block
/// freed, up to 32 MiB, and from then on carves the engine's per-rebuild arrays (megabytes
/// each) out of its heaps, where the freed ones linger: on the published charge that held
/// 20% more resident memory than the live data needed.
fn fixed_mmap_threshold() {
    #[cfg(all(target_os = "linux", target_env = "gnu"))]
    // SAFETY: mallopt only sets an allocator parameter; called first in main, before any
    // other thread exists.
    unsafe {
        libc::mallopt(libc::M_MMAP_THRESHOLD, 128 * 1024);
    }
}
