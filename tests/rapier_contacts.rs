//! The rapier engine against the answers of issue #5: restitution of balls and hulls (plate and
//! pair, several e), momentum of an isolated pair, stick and slide on an incline, a settled hull
//! bed at rest, no tunnelling at pour speed. Tolerances are set and justified in
//! `src/verify/hulls.rs`; the same checks are `hopper-dem verify --only rapier-...`.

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
fn restitution_and_momentum_of_balls_and_hulls() {
    assert_group("rapier-restitution");
}

#[test]
fn hull_sticks_below_and_slides_above_the_friction_angle() {
    assert_group("rapier-incline");
}

#[test]
fn settled_hull_bed_stays_at_rest() {
    assert_group("rapier-rest");
}

#[test]
fn hulls_at_pour_speed_do_not_pass_through_walls() {
    assert_group("rapier-walls");
}
