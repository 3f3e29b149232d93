//! Every contact law against its analytic answer, one test per group of `hopper-dem verify`:
//! the sphere engine (tolerances set and justified in `src/verify/cases.rs`) and the rapier
//! engine's balls and hulls (issue #5: restitution and momentum, incline, a settled hull bed,
//! no tunnelling at pour speed; tolerances in `src/verify/hulls.rs`), and the rapier engine's DEM
//! law (issue #15: both engines on the same sphere scenes, hull impacts, incline, rocking;
//! tolerances in `src/verify/dem.rs`).

use hopper_dem::scene::schema::{HullOverlap, TwistingModel};
use hopper_dem::verify;

fn assert_group(name: &str) {
    let checks = verify::group(name);
    assert!(!checks.is_empty(), "group {name} has no checks");
    let failed: Vec<String> = checks
        .iter()
        .filter(|c| !c.pass)
        .map(|c| {
            format!(
                "{}: expected {:.6e}, measured {:.6e}, error {:.3e} > {:.1e}",
                c.name, c.expected, c.measured, c.error, c.tolerance
            )
        })
        .collect();
    assert!(failed.is_empty(), "{}", failed.join("\n"));
}

#[test]
fn hertz_impact_duration_and_peak_overlap() {
    assert_group("hertz");
}

#[test]
fn restitution_particle_particle_and_wall() {
    assert_group("restitution");
}

#[test]
fn oblique_impact_coulomb_sliding() {
    assert_group("oblique");
}

#[test]
fn rolling_resistance_stopping_distance() {
    assert_group("rolling");
}

#[test]
fn coulomb_slip_sliding_to_rolling() {
    assert_group("slip");
}

#[test]
fn incline_rolls_slides_and_sticks() {
    assert_group("incline");
}

#[test]
fn elastic_gas_conserves_energy() {
    assert_group("energy");
}

#[test]
fn bed_at_rest_does_not_creep() {
    assert_group("rest");
}

/// The twisting resistance on both engines: spin-down at the full-slip torque, the twist's
/// period and its damped stop, and the engines step by step.
#[test]
fn twisting_resistance_against_the_hertz_patch() {
    assert_group("twisting");
}

#[test]
fn rapier_restitution_and_momentum_of_balls_and_hulls() {
    assert_group("rapier-restitution");
}

#[test]
fn rapier_hull_sticks_below_and_slides_above_the_friction_angle() {
    assert_group("rapier-incline");
}

#[test]
fn rapier_settled_hull_bed_stays_at_rest() {
    assert_group("rapier-rest");
}

#[test]
fn rapier_hulls_at_pour_speed_do_not_pass_through_walls() {
    assert_group("rapier-walls");
}

/// The whole `hopper-dem verify`, as a user runs it: its groups step in parallel, and rapier
/// engines stepping side by side in one pool used to wait for each other for ever (each step
/// hands work to a spare worker and waits for it). A watchdog turns a hang into a failure.
#[test]
fn the_verify_command_runs_every_group_side_by_side_and_passes() {
    use std::time::{Duration, Instant};
    let mut child = std::process::Command::new(env!("CARGO_BIN_EXE_hopper-dem"))
        .args(["verify", "--json"])
        .stdout(std::process::Stdio::piped())
        .spawn()
        .expect("start hopper-dem verify");
    let mut stdout = child.stdout.take().expect("stdout");
    let reader = std::thread::spawn(move || {
        let mut out = String::new();
        std::io::Read::read_to_string(&mut stdout, &mut out).map(|_| out)
    });
    // About 10 s on two cores; ten minutes means it is stuck.
    let limit = Duration::from_secs(600);
    let t0 = Instant::now();
    let status = loop {
        if let Some(s) = child.try_wait().expect("wait for hopper-dem verify") {
            break s;
        }
        if t0.elapsed() > limit {
            let _ = child.kill();
            panic!("hopper-dem verify still running after {limit:?}: hung");
        }
        std::thread::sleep(Duration::from_millis(100));
    };
    let out = reader.join().expect("reader thread").expect("read the report");
    let report: serde_json::Value = serde_json::from_str(&out).expect("verify --json prints JSON");
    let checks = report.as_array().expect("a list of checks");
    assert!(checks.len() >= 60, "only {} checks", checks.len());
    assert!(status.success(), "verify failed: {out}");
}

/// Issue #15's acceptance test: the same placed sphere scenes on both engines agree to 1e-6.
#[test]
fn sphere_and_rapier_engines_run_one_contact_law() {
    assert_group("equivalence");
}

#[test]
fn rapier_dem_law_hull_restitution_and_straight_rebound() {
    assert_group("dem-restitution");
}

#[test]
fn rapier_dem_law_vertex_contact_duration_and_pair_momentum() {
    assert_group("dem-contact");
}

#[test]
fn rapier_dem_law_hull_incline_stick_and_slide() {
    assert_group("dem-incline");
}

#[test]
fn rapier_dem_law_hull_stops_rocking() {
    assert_group("dem-rest");
}

fn assert_check(c: verify::Check) {
    assert!(
        c.pass,
        "{}: expected {:.6e}, measured {:.6e}, error {:.3e} > {:.1e}",
        c.name, c.expected, c.measured, c.error, c.tolerance
    );
}

#[test]
fn rapier_dem_law_elastic_hull_gas_keeps_its_energy() {
    assert_group("dem-gas");
}

/// The elastic hull gas on the default overlap (the hull pairs' depth) over 40 more seeds than
/// `verify` runs (6 to 45), at the verification step (0.05 T_R) and at half of it, with the
/// spreads printed. The law is the exact gradient of a continuously differentiable energy, so
/// what moves a gas's energy is velocity Verlet's error, which falls as the step squared:
/// - at half the step each gas is within the 0.5%;
/// - halving the step cuts the RMS of the changes by at least 3 (the square of the step gives
///   4; a law that was not the gradient of its energy, or jumped, would not fall);
/// - at the verification step each is within 1%: the RMS there is 0.22% (seeds 1 to 25), and a
///   gas's change is a sum over some hundreds of collisions of either sign, so 1% is 4.5 RMS.
///
/// Measured at 0.05 T_R: from -0.519% to +0.403%, RMS 0.221%, 39 of 40 within 0.5% (seed 25
/// is beyond, the one seed of 1 to 45); at 0.025 T_R: from -0.081% to +0.102%, RMS 0.047%, all
/// within 0.5%: the RMS fell 4.7 times.
#[test]
#[ignore = "forty elastic hull gases at two steps, about 15 minutes on one core"]
fn rapier_dem_law_elastic_hull_gas_keeps_its_energy_over_forty_seeds() {
    let seeds: Vec<u64> = (6..46).collect();
    let mut rms = vec![];
    for (step_factor, each) in [(1.0, 0.01), (0.5, 0.005)] {
        let checks = verify::dem::hull_gases_of(&seeds, HullOverlap::Depth, step_factor, each);
        let (runs, mean) = checks.split_at(seeds.len());
        let mut change: Vec<f64> = runs.iter().map(|c| c.measured / c.expected - 1.0).collect();
        change.sort_by(f64::total_cmp);
        let within = |bound: f64| change.iter().filter(|d| d.abs() <= bound).count();
        rms.push((change.iter().map(|d| d * d).sum::<f64>() / change.len() as f64).sqrt());
        println!(
            "elastic hull gas, {} seeds at {step_factor} times the step: relative energy change from {:+.3}% to \
             {:+.3}%, median {:+.3}%, mean {:+.3}%, rms {:.3}%; {} within 0.5%, {} within 1%",
            change.len(),
            100.0 * change[0],
            100.0 * change[change.len() - 1],
            100.0 * change[change.len() / 2],
            100.0 * mean[0].measured,
            100.0 * rms[rms.len() - 1],
            within(0.005),
            within(0.01)
        );
        for c in checks {
            assert_check(c);
        }
    }
    assert!(rms[1] * 3.0 <= rms[0], "halving the step cut the RMS from {:.3e} to {:.3e} only", rms[0], rms[1]);
}

/// The energy ledger of the elastic hull gas books every contact: over 0.1 s of gas seed 1 on
/// parry's manifolds (hull pairs and hulls on the box's walls both touching; the depth's
/// ledgers close likewise in [`gas_splits`]), the contacts' work in the half
/// kicks is the change of kinetic energy to 1e-7 of the gas's energy, and the parts add up to
/// the total. What is left unbooked is the orientation drift at fixed L, which changes
/// ½ L·I⁻¹L by the rotation rule's third-order error: measured -4.3e-9 at this step, 1.7e-9
/// and 1.4e-10 at a half and a quarter of it. A force applied outside the kicks, or a contact
/// the ledger missed, would show at the contacts' own size (their parts are 1e-4 to 3e-3).
#[test]
fn the_energy_ledger_books_every_contact_of_the_hull_gas() {
    let (mut e, dt) = verify::dem::hull_gas_engine_of(1, HullOverlap::Manifold);
    let s = verify::ledger::split(&mut e, dt, (0.1 / dt) as u64);
    assert!(s.unbooked.abs() < 1e-7, "{s:?}");
    assert!(s.pair_change != 0.0 && s.pair_smooth != 0.0 && s.wall_smooth != 0.0, "no contacts booked: {s:?}");
    let parts = s.pair_change + s.pair_smooth + s.wall_change + s.wall_smooth + s.unbooked;
    assert!((parts - s.total).abs() < 1e-12, "{parts} against {}", s.total);
}

/// The elastic hull gas's energy change after 0.5 s for seeds 1 to 25 with the hull pairs'
/// overlap `overlap`, at `dt_factor` times the verification step, split by contact, printed;
/// each ledger closes as in the test above.
fn gas_splits(overlap: HullOverlap, dt_factor: f64) -> Vec<(u64, verify::ledger::Split)> {
    use rayon::prelude::*;
    let splits: Vec<(u64, verify::ledger::Split)> = (1..=25u64)
        .into_par_iter()
        .map(|seed| {
            let (mut e, dt) = verify::dem::hull_gas_engine_of(seed, overlap);
            let dt = dt * dt_factor;
            (seed, verify::ledger::split(&mut e, dt, (0.5 / dt) as u64))
        })
        .collect();
    println!("seed  total%  pair-change%  pair-smooth%  wall-change%  wall-smooth%  unbooked");
    for (seed, s) in &splits {
        let p = |x: f64| format!("{:+.3}", 100.0 * x);
        let row = [p(s.total), p(s.pair_change), p(s.pair_smooth), p(s.wall_change), p(s.wall_smooth)];
        println!("{seed:>4}  {}  {:.1e}", row.join("  "), s.unbooked);
        assert!(s.unbooked.abs() < 1e-7, "seed {seed}: {s:?}");
    }
    let rms = (splits.iter().map(|s| s.1.total * s.1.total).sum::<f64>() / splits.len() as f64).sqrt();
    println!("RMS {:.3}%, beyond 0.5%: {}", 100.0 * rms, splits.iter().filter(|s| s.1.total.abs() > 5e-3).count());
    splits
}

/// The split of `docs/polyhedral-law-energy.md` ("The gas's error contact by contact") at the
/// verification step (0.05 T_R), on parry's manifolds (the default), printed.
#[test]
#[ignore = "a measurement for the docs: 25 gases, about 2 minutes on 2 cores"]
fn the_elastic_hull_gas_energy_split_by_contact() {
    gas_splits(HullOverlap::Manifold, 1.0);
}

/// The same on the hull pairs' penetration depth (`hull_overlap: Depth`), printed.
#[test]
#[ignore = "a measurement for the docs: 25 gases, about 16 s on 2 cores"]
fn the_elastic_hull_gas_on_the_depth_energy_split_by_contact() {
    gas_splits(HullOverlap::Depth, 1.0);
}

/// The same on the depth at half the verification step (0.025 T_R), printed: that law is
/// the gradient of a continuously differentiable δ (its contacts rounded), so what is left is
/// the explicit step's error, which falls as its square. Measured: RMS 0.22% and 1 of 25 beyond
/// the 0.5% at 0.05 T_R (seed 25, -0.52%), RMS 0.05% and none beyond at 0.025 T_R
/// (`docs/polyhedral-law-energy.md`).
#[test]
#[ignore = "a measurement for the docs: 25 gases at half the step, about 33 s on 2 cores"]
fn the_elastic_hull_gas_on_the_depth_energy_split_by_contact_at_half_the_step() {
    gas_splits(HullOverlap::Depth, 0.5);
}

#[test]
fn rapier_dem_law_elastic_hull_impacts_keep_their_energy() {
    assert_group("dem-impacts");
}

#[test]
fn rapier_dem_law_elastic_hull_pairs_keep_their_energy() {
    assert_group("dem-pairs");
}

/// The bed of 144 coke-a hulls on the DEM law with twisting resistance over more seeds of its
/// orientations than `verify` runs (1 to 16 besides its 11), each to come to rest and not creep.
/// Measured: all end at rest to round-off (largest displacement over 0.2 s 3.7e-11 D, peak KE /
/// m 3.3e-22 J/kg). Without twisting resistance seeds 7 and 14 fail (`docs/hull-bed-at-rest.md`).
#[test]
#[ignore = "fifteen hull beds, a few minutes"]
fn rapier_dem_law_hull_beds_come_to_rest_over_fifteen_seeds() {
    let seeds = (1..=16).filter(|&s| s != verify::dem::BED_SEED);
    beds_come_to_rest(seeds, HullOverlap::Manifold);
}

/// [`rapier_dem_law_hull_beds_come_to_rest_over_fifteen_seeds`] with the hull pairs on the
/// penetration depth (`hull_overlap: Depth`), seeds 1 to 16: what the depth needs to become
/// the default. Measured: all within the limits; seed 6 moves 4.0e-6 D over 0.2 s with a peak
/// KE / m of 7.9e-9 J/kg, the others 2.9e-9 D or less. Before the depth rounded its contacts, 4
/// of the 16 crept, by up to 1.8e-2 D, where a resting pair's least axis kept moving between two
/// faces and turned its force (`docs/polyhedral-law-energy.md`).
#[test]
#[ignore = "sixteen hull beds on the depth, 418 s on 2 cores"]
fn rapier_dem_law_hull_beds_on_the_depth_come_to_rest_over_sixteen_seeds() {
    beds_come_to_rest(1..=16, HullOverlap::Depth);
}

/// Runs the hull bed at rest on each of `seeds` with `overlap` and fails with every check that
/// did not pass.
fn beds_come_to_rest(seeds: impl Iterator<Item = u64>, overlap: HullOverlap) {
    let mut failed = vec![];
    for seed in seeds {
        for c in verify::dem::hull_bed_at_rest_of(seed, TwistingModel::Patch, overlap) {
            println!(
                "{}: {:.3e} (tolerance {:.1e}){}",
                c.name,
                c.measured,
                c.tolerance,
                if c.pass { "" } else { " FAILS" }
            );
            failed.extend((!c.pass).then_some(c.name));
        }
    }
    assert!(failed.is_empty(), "{} of the checks fail: {failed:?}", failed.len());
}
