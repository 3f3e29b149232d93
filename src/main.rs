//! The `hopper-dem` binary: all of it lives in [`hopper_dem::cli`].

fn main() -> std::process::ExitCode {
    hopper_dem::cli::main()
}
