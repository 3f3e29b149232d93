//! Bulk discharge through a flat orifice against Beverloo et al. (1961):
//! W = C ρ_b √g (D0 - k d)^{5/2}, C = 0.58, k = 1.5, ρ_b measured by the run after settling.
//! Full scale only (minutes per orifice): `cargo test --release --test it beverloo:: -- --ignored
//! --nocapture` runs `scenes/beverloo-d{24,30,36}.ron` and prints the comparison.

use hopper_dem::run::{run, RunOptions};
use std::path::Path;

fn rate(d0_mm: u32) -> (f64, f64) {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join(format!("scenes/beverloo-d{d0_mm}.ron"));
    let s = hopper_dem::scene::load(&path).unwrap_or_else(|e| panic!("{e}"));
    let out = run(&s, &RunOptions { quiet: true, ..Default::default() }).unwrap_or_else(|e| panic!("{e}")).summary;
    (out.discharge_rate.expect("flow").mean, out.bulk_density.expect("bulk density").kg_per_m3)
}

#[test]
#[ignore = "full Beverloo runs: minutes; run with --ignored --nocapture"]
fn discharge_rate_follows_beverloo() {
    let d = 4.0e-3;
    let mut pts = vec![];
    println!("{:>6} {:>12} {:>12} {:>12} {:>8}", "D0 mm", "rho_b", "W kg/s", "Beverloo", "ratio");
    for d0 in [24, 30, 36] {
        let (w, rho_b) = rate(d0);
        let pred = 0.58 * rho_b * 9.81f64.sqrt() * (d0 as f64 * 1e-3 - 1.5 * d).powf(2.5);
        println!("{d0:>6} {rho_b:>12.1} {w:>12.5} {pred:>12.5} {:>8.3}", w / pred);
        assert!((w / pred - 1.0).abs() < 0.15, "D0 = {d0} mm: {w} vs {pred}");
        pts.push(((d0 as f64 * 1e-3 - 1.5 * d).ln(), w.ln()));
    }
    // Least-squares slope of ln W against ln(D0 - k d): the 5/2 power.
    let n = pts.len() as f64;
    let (mx, my) = (pts.iter().map(|p| p.0).sum::<f64>() / n, pts.iter().map(|p| p.1).sum::<f64>() / n);
    let slope =
        pts.iter().map(|p| (p.0 - mx) * (p.1 - my)).sum::<f64>() / pts.iter().map(|p| (p.0 - mx).powi(2)).sum::<f64>();
    println!("exponent {slope:.3} (Beverloo: 2.5)");
    assert!((slope - 2.5).abs() < 0.25, "exponent {slope}");
}
