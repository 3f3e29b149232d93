//! All integration tests in one binary: each file below was its own test binary, and linking
//! 16 release binaries with LTO took most of CI's time. Run one group with
//! `cargo test --release --test it GROUP::` (e.g. `checkpoints::`), the ignored full-scale runs
//! with `-- --ignored`.

mod analytic_contacts;
mod bad_input;
mod benchmark;
mod beverloo;
mod checkpoints;
mod compare_seeds;
mod determinism;
mod extremes;
mod hopper_segregation;
mod instability;
mod mesh_walls;
mod outputs;
mod pour;
mod proptest_scenes;
mod rapier_hopper;
mod scene_files;
mod settle;
mod slurm;
mod sweep;
mod verification_scenes;
mod vtk_frames;
