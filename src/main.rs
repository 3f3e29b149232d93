//! The `hopper-dem` binary: the command line ([`cli`]) over the `hopper_dem` library.

mod cli;

fn main() -> std::process::ExitCode {
    fixed_mmap_threshold();
    cli::main()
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
