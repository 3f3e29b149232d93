//! `hopper-dem verify`: the sphere engine against analytic answers (Hertz impact, restitution,
//! oblique impact, rolling resistance, Coulomb slip, incline, energy conservation, a bed at
//! rest, twisting), the rapier engine's DEM law (`dem`: the same sphere scenes on both engines, and
//! hulls; `dem_pairs`: isolated hull pairs and balls on hulls) and its solver model (`hulls`),
//! printed as a table of expected, measured, error and tolerance.

pub mod cases;
pub mod dem;
pub mod dem_pairs;
pub mod harness;
pub mod hulls;
pub mod ledger;
pub mod twisting;

use rayon::prelude::*;
use serde::Serialize;

/// One measured-against-analytic comparison.
#[derive(Debug, Clone, Serialize)]
pub struct Check {
    /// What is compared.
    pub name: String,
    /// Unit of the values.
    pub unit: &'static str,
    /// Analytic value.
    pub expected: f64,
    /// Simulated value.
    pub measured: f64,
    /// Error: relative (|m-e|/|e|) or absolute, as `relative` says.
    pub error: f64,
    /// Tolerance on `error`.
    pub tolerance: f64,
    /// Whether `error` is relative.
    pub relative: bool,
    /// Whether it passes.
    pub pass: bool,
    /// Why the check could not be measured (its run failed), if so.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub failure: Option<String>,
}

impl Check {
    /// A check on the relative error.
    pub fn rel(name: String, unit: &'static str, expected: f64, measured: f64, tolerance: f64) -> Check {
        let error = ((measured - expected) / expected).abs();
        Check::measured(name, unit, (expected, measured), error, tolerance, true)
    }

    /// A check on the absolute error.
    pub fn abs(name: String, unit: &'static str, expected: f64, measured: f64, tolerance: f64) -> Check {
        let error = (measured - expected).abs();
        Check::measured(name, unit, (expected, measured), error, tolerance, false)
    }

    /// A measured check: it passes when `error` is within `tolerance`.
    fn measured(
        name: String,
        unit: &'static str,
        (expected, measured): (f64, f64),
        error: f64,
        tolerance: f64,
        relative: bool,
    ) -> Check {
        Check { name, unit, expected, measured, error, tolerance, relative, pass: error <= tolerance, failure: None }
    }

    /// A check whose run failed: it fails, with the reason.
    pub fn failed(name: String, reason: String) -> Check {
        let nan = f64::NAN;
        Check {
            name,
            unit: "-",
            expected: nan,
            measured: nan,
            error: nan,
            tolerance: nan,
            relative: false,
            pass: false,
            failure: Some(reason),
        }
    }
}

/// Names of the case groups, in table order.
pub const GROUPS: [&str; 21] = [
    "hertz",
    "restitution",
    "oblique",
    "rolling",
    "slip",
    "incline",
    "energy",
    "rest",
    "twisting",
    "rapier-restitution",
    "rapier-incline",
    "rapier-rest",
    "rapier-walls",
    "equivalence",
    "dem-restitution",
    "dem-contact",
    "dem-incline",
    "dem-rest",
    "dem-gas",
    "dem-impacts",
    "dem-pairs",
];

/// Runs one group of cases.
pub fn group(name: &str) -> Vec<Check> {
    use crate::scene::schema::RollingModel;
    match name {
        "hertz" => [cases::hertz(false), cases::hertz(true)].concat(),
        "restitution" => {
            [false, true].iter().flat_map(|&w| [0.2, 0.45, 0.7, 0.9].map(|e| cases::restitution(w, e))).collect()
        }
        "oblique" => [40.0, 55.0, 70.0, 80.0].iter().flat_map(|&t| cases::oblique(t)).collect(),
        "rolling" => vec![cases::rolling(RollingModel::Cdt), cases::rolling(RollingModel::Epsd)],
        "slip" => cases::sliding_to_rolling(),
        "incline" => vec![
            cases::incline(20.0, 0.2, 0.0),
            cases::incline(45.0, 0.2, 0.0),
            cases::incline(10.0, 0.5, 0.3),
            cases::incline(30.0, 0.5, 0.3),
        ],
        "energy" => vec![cases::energy_gas()],
        "rest" => cases::bed_at_rest(),
        "twisting" => twisting::twisting(),
        "rapier-restitution" => {
            let shapes = [None, Some(hulls::builtin_shape("cube"))];
            let mut out = vec![];
            for sh in &shapes {
                for e in [0.2, 0.45, 0.7, 0.9] {
                    out.push(hulls::plate_drop(sh.clone(), e));
                    out.extend(hulls::pair_impact(sh.clone(), e));
                }
            }
            out
        }
        "rapier-incline" => vec![hulls::incline(20.0, 0.5), hulls::incline(35.0, 0.5), hulls::incline(10.0, 0.1)],
        "rapier-rest" => hulls::hull_bed_at_rest(),
        "rapier-walls" => vec![hulls::no_tunnelling(3.0)],
        "equivalence" => dem::equivalence(),
        "dem-restitution" => ["face", "edge", "vertex"]
            .iter()
            .flat_map(|w| [0.2, 0.45, 0.7, 0.9].iter().flat_map(move |&e| dem::cube_drop(w, e)))
            .collect(),
        "dem-contact" => {
            let mut v = vec![dem::vertex_contact_duration()];
            v.extend([0.2, 0.45, 0.7, 0.9].iter().flat_map(|&e| dem::cube_pair(e)));
            v
        }
        "dem-incline" => vec![dem::incline(20.0, 0.5), dem::incline(35.0, 0.5), dem::incline(10.0, 0.1)],
        "dem-rest" => [dem::no_rocking(), dem::hull_bed_at_rest(), dem::hull_bed_at_rest_on_the_depth()].concat(),
        "dem-gas" => dem::hull_gases(),
        "dem-impacts" => dem::elastic_hull_impacts(200),
        "dem-pairs" => {
            let mut v = dem_pairs::elastic_hull_pairs(200);
            v.extend(dem_pairs::elastic_hull_pairs_on_depth(200));
            v.extend(dem_pairs::elastic_ball_hull_pairs(200));
            v.extend([0.2, 0.5, 0.9].into_iter().flat_map(dem_pairs::ball_on_cube));
            v
        }
        _ => vec![],
    }
}

/// Runs one group and reports a run that fails (an engine error, an invalid verification
/// scene: the cases stop on them) as one failed check of the group with the reason, so a
/// failing run is a result of the suite, not the end of it.
pub fn group_checked(name: &str) -> Vec<Check> {
    checked(name, || group(name))
}

/// `f`'s checks, or one failed check named after `name` with the reason `f` stopped on.
fn checked(name: &str, f: impl FnOnce() -> Vec<Check> + std::panic::UnwindSafe) -> Vec<Check> {
    match std::panic::catch_unwind(f) {
        Ok(checks) => checks,
        Err(payload) => {
            let reason = payload
                .downcast_ref::<String>()
                .cloned()
                .or_else(|| payload.downcast_ref::<&str>().map(|s| s.to_string()))
                .unwrap_or_else(|| "the run stopped without a message".into());
            vec![Check::failed(format!("{name}: the verification run failed"), reason)]
        }
    }
}

/// Runs every group (in parallel; each case is deterministic on its own).
pub fn suite() -> Vec<Check> {
    GROUPS.par_iter().map(|g| group_checked(g)).collect::<Vec<_>>().concat()
}

/// Prints the table.
pub fn print_table(checks: &[Check]) {
    println!("{:<62} {:>13} {:>13} {:>10} {:>9}  pass", "test", "expected", "measured", "error", "tolerance");
    for c in checks {
        if let Some(why) = &c.failure {
            println!("{:<62} FAIL: {}", c.name, why.replace('\n', " "));
            continue;
        }
        let kind = if c.relative { "rel" } else { "abs" };
        println!(
            "{:<62} {:>13.6e} {:>13.6e} {:>6.2e} {kind} {:>9.1e}  {}",
            format!("{} [{}]", c.name, c.unit),
            c.expected,
            c.measured,
            c.error,
            c.tolerance,
            if c.pass { "pass" } else { "FAIL" }
        );
    }
    let failed = checks.iter().filter(|c| !c.pass).count();
    println!("{} passed, {} failed", checks.len() - failed, failed);
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_group_whose_run_fails_is_a_failed_check_with_the_reason() {
        let checks = checked("dem-rest", || panic!("verification run failed: {}", "unstable at step 3"));
        assert_eq!(checks.len(), 1);
        let c = &checks[0];
        assert!(!c.pass && c.name == "dem-rest: the verification run failed", "{c:?}");
        assert_eq!(c.failure.as_deref(), Some("verification run failed: unstable at step 3"));
        // A static message too, and a group that runs is passed through.
        assert_eq!(
            checked("g", || panic!("stopped")).first().and_then(|c| c.failure.clone()).as_deref(),
            Some("stopped")
        );
        let ok = checked("g", || vec![Check::abs("x".into(), "m", 1.0, 1.0, 0.0)]);
        assert!(ok.len() == 1 && ok[0].pass && ok[0].failure.is_none());
    }
}
