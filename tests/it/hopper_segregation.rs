//! A central pour into a funnel-flow hopper segregates by size, and discharge reverses it:
//! fines gather under the pour point and leave first; coarse roll to the wall and leave last
//! (Standish 1985 on a model PW hopper). Mass is conserved to the particle. The scene runs once
//! and every test reads its summary.

use hopper_dem::output::summary::Summary;
use hopper_dem::run::{run, RunOptions};
use std::path::Path;
use std::sync::OnceLock;

fn summary() -> &'static Summary {
    static S: OnceLock<Summary> = OnceLock::new();
    S.get_or_init(|| {
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/scenes/good/hopper-small.ron");
        let scene = hopper_dem::scene::load(&path).unwrap_or_else(|e| panic!("{e}"));
        run(&scene, &RunOptions { quiet: true, ..Default::default() }).unwrap_or_else(|e| panic!("{e}")).summary
    })
}

#[test]
fn every_stage_completes() {
    let s = summary();
    for st in &s.stages {
        assert!(st.completed, "{} did not complete: {}", st.kind, st.ended_by);
    }
}

#[test]
fn mass_is_conserved_to_the_particle() {
    let m = &summary().mass_balance;
    assert_eq!(m.rejected, 0, "particles not inserted");
    assert_eq!(m.escaped, 0, "particles escaped the hopper");
    assert_eq!(m.inserted, m.in_bin + m.discharged);
    assert!((m.inserted_kg - m.in_bin_kg - m.discharged_kg).abs() < 1e-12 * m.inserted_kg);
    assert!(m.discharged as f64 >= 0.99 * m.inserted as f64, "hopper did not empty: {m:?}");
}

#[test]
fn fines_gather_at_the_centre_and_coarse_at_the_wall_after_the_pour() {
    let r = summary().radial.as_ref().expect("radial profile after filling");
    let f = &r.mass_fraction;
    let n = f.len();
    let outer = |c: usize| f[n / 2..].iter().map(|row| row[c]).sum::<f64>() / (n - n / 2) as f64;
    // Feed 0.5 / 0.5. The centre annulus is the richest in fines and the poorest in coarse of
    // all annuli, and the outer half of the bed is coarse-rich. (With 167 coarse particles a
    // single annulus at the wall is too noisy to rank on its own.)
    assert!(f.iter().all(|row| row[0] <= f[0][0]), "fines not highest at the centre: {f:?}");
    assert!(f[0][0] > 0.55, "fines at the centre {:.3}", f[0][0]);
    assert!(outer(1) > 0.52 && outer(0) < 0.48, "outer half: fines {:.3}, coarse {:.3}", outer(0), outer(1));
}

#[test]
fn early_outflow_is_fines_rich_and_late_outflow_coarse_rich() {
    let d = summary().discharge.as_ref().expect("discharge curve");
    let n = d.mass_fraction.len();
    let mean = |rows: &[Vec<f64>], c: usize| rows.iter().map(|r| r[c]).sum::<f64>() / rows.len() as f64;
    let early = mean(&d.mass_fraction[..n * 3 / 10], 0);
    let late = mean(&d.mass_fraction[n * 7 / 10..], 0);
    assert!(early > 0.5 && late < 0.5 && early > late + 0.1, "fines early {early:.3}, late {late:.3}");
    assert!(summary().segregation_index.unwrap_or(0.0) > 0.05);
}

#[test]
fn flow_figures_are_reported() {
    let f = summary().discharge_rate.as_ref().expect("flow continuity");
    assert!(f.mean > 0.0 && f.cv >= 0.0 && f.longest_stall_s >= 0.0);
}

#[test]
fn overlaps_stay_small() {
    // At G = 2 MPa a 7 mm grain falling 0.1 m onto a 3 mm one resting on the gate drives the
    // small one about 0.2 d deep (Hertz with the coarse grain's mass); resting contacts stay
    // near 0.01 d. 0.25 d is far below the 0.5 d at which a run is stopped.
    let s = summary();
    assert!(s.stability.max_overlap_ratio < 0.25, "{}", s.stability.max_overlap_ratio);
    assert_eq!(s.stability.escaped, 0);
}
