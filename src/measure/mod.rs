//! Measurements on frames and on the record of discharged particles: the in-bin radial size
//! distribution (equal-area annuli) with the top-surface profile, the discharge segregation
//! curve (Standish-style, equal discharged-mass samples), a segregation index, flow
//! continuity, and the bulk density of a settled bed. Reads only plain data.

pub mod stats;

use crate::engine::Frame;
use crate::scene::Scene;
use serde::{Deserialize, Serialize};

/// One discharged (or escaped) particle.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct DischargeRecord {
    /// When it crossed the capture plane, s.
    pub time_s: f64,
    /// Class id.
    pub class: u16,
    /// Mass, kg.
    pub mass_kg: f64,
}

/// Radial size distribution in equal-area annuli about the z axis.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Radial {
    /// Outer radius of each annulus, m.
    pub r_outer: Vec<f64>,
    /// Class names.
    pub classes: Vec<String>,
    /// Mass fraction of each class in each annulus, `[bin][class]`.
    pub mass_fraction: Vec<Vec<f64>>,
    /// Deviation of each fraction from the feed's, `[bin][class]`.
    pub deviation_from_feed: Vec<Vec<f64>>,
    /// Mass in each annulus, kg.
    pub mass_kg: Vec<f64>,
    /// Height of the top surface in each annulus (highest particle top), m.
    pub surface_height_m: Vec<f64>,
}

/// Discharge segregation curve.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Discharge {
    /// Cumulative discharged mass fraction at the middle of each sample, of the mass
    /// discharged in all (dimensionless).
    pub discharged_fraction: Vec<f64>,
    /// Class names.
    pub classes: Vec<String>,
    /// Mass fraction of each class in each sample, `[sample][class]`.
    pub mass_fraction: Vec<Vec<f64>>,
    /// Time at the middle of each sample, s.
    pub time_s: Vec<f64>,
}

/// Flow continuity of the discharge. Exits are recorded at the run's capture checks (every
/// 1 ms of simulated time), so durations are resolved to that.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Flow {
    /// Mean mass rate between 20% and 80% of the discharged mass, kg/s.
    pub mean: f64,
    /// Coefficient of variation of the rate over 20 equal time bins in that window.
    pub cv: f64,
    /// Longest interval with no particle discharged within the stall window, s.
    pub longest_stall_s: f64,
    /// Mass discharged, kg.
    pub mass_kg: f64,
    /// Duration from the first to the last particle, s.
    pub duration_s: f64,
    /// Duration of the fixed windows of `cv_windows`, s.
    #[serde(default)]
    pub window_s: f64,
    /// Coefficient of variation of the rate over consecutive windows of `window_s` in the
    /// 20-80% window (`None` when it holds fewer than two).
    #[serde(default)]
    pub cv_windows: Option<f64>,
    /// An interval with no exit longer than this is a stall, s.
    #[serde(default)]
    pub stall_threshold_s: f64,
    /// Duration of the stall window, s: from the first exit to the one that brings the
    /// discharged mass to [`STALL_WINDOW_FRACTION`] of the total.
    #[serde(default)]
    pub stall_window_s: f64,
    /// Number of stalls in the stall window.
    #[serde(default)]
    pub stalls: usize,
    /// Their total duration, s.
    #[serde(default)]
    pub stall_total_s: f64,
    /// Fraction of the stall window the orifice was blocked (in a stall).
    #[serde(default)]
    pub blocked_fraction: f64,
    /// Mean mass discharged between two stalls in the stall window, kg: the avalanche size of intermittent silo
    /// flow (Zuriguel et al., Phys. Rev. E 71, 051303, 2005, count grains between clogs).
    #[serde(default)]
    pub mean_avalanche_kg: f64,
    /// The discharge stopped with particles left at rest above the orifice: an arch (or a
    /// dead zone) formed and held until the stall timeout.
    #[serde(default)]
    pub flow_stopped: bool,
}

pub use crate::scene::schema::{RATE_WINDOW_S, STALL_THRESHOLD_S};

/// Stalls are counted until this fraction of the discharged mass is out. A gap is a blocked
/// orifice only while the hopper still holds a charge above it: the last 5% is the heel running
/// off the cone, where a single grain rolling round the cone for a second after the rest has
/// gone (seen in the reduced hopper) would otherwise count as the orifice blocked for that long.
pub const STALL_WINDOW_FRACTION: f64 = 0.95;

/// Feed mass fraction of each class (from fill counts, else from placed particles).
pub fn feed_fractions(s: &Scene) -> Vec<f64> {
    let m: Vec<f64> = s.classes.iter().map(|c| c.fill_count as f64 * c.mass_kg).collect();
    let total: f64 = m.iter().sum();
    m.iter().map(|x| if total > 0.0 { x / total } else { 0.0 }).collect()
}

/// Radial profile of a frame in `bins` equal-area annuli about the z axis, out to the
/// outermost centre of the coarsest particles. Particles are binned by centre, and finer
/// centres get closer to a wall than coarse ones; an annulus beyond the last coarse centre
/// would hold fines only, so that rim layer is counted in the last annulus.
pub fn radial(frame: &Frame, n_classes: usize, bins: usize, classes: &[String], feed: &[f64]) -> Option<Radial> {
    if frame.is_empty() || bins == 0 {
        return None;
    }
    let rho: Vec<f64> = frame.position_m.iter().map(|x| (x[0] * x[0] + x[1] * x[1]).sqrt()).collect();
    let r_big = frame.radius_m.iter().copied().fold(0.0, f64::max);
    let coarse = (0..frame.len()).filter(|&i| frame.radius_m[i] >= 0.999 * r_big);
    let r_max = coarse.map(|i| rho[i]).fold(0.0, f64::max).max(1e-12) * (1.0 + 1e-9);
    let r_outer: Vec<f64> = (1..=bins).map(|k| r_max * (k as f64 / bins as f64).sqrt()).collect();
    let mut mass = vec![vec![0.0; n_classes]; bins];
    let mut top = vec![f64::NEG_INFINITY; bins];
    for i in 0..frame.len() {
        let b = (((rho[i] / r_max).powi(2) * bins as f64) as usize).min(bins - 1);
        mass[b][frame.class[i] as usize] += frame.mass_kg[i];
        top[b] = top[b].max(frame.position_m[i][2] + frame.radius_m[i]);
    }
    let mass_kg: Vec<f64> = mass.iter().map(|m| m.iter().sum()).collect();
    let mass_fraction: Vec<Vec<f64>> = mass
        .iter()
        .zip(&mass_kg)
        .map(|(m, t)| m.iter().map(|x| if *t > 0.0 { x / t } else { 0.0 }).collect())
        .collect();
    let deviation_from_feed =
        mass_fraction.iter().map(|row| row.iter().zip(feed).map(|(a, f)| a - f).collect()).collect();
    Some(Radial {
        r_outer,
        classes: classes.to_vec(),
        mass_fraction,
        deviation_from_feed,
        mass_kg,
        surface_height_m: top,
    })
}

/// Discharge curve in `samples` equal-mass samples of the outflow, in order of discharge.
pub fn discharge_curve(
    records: &[DischargeRecord],
    n_classes: usize,
    samples: usize,
    classes: &[String],
) -> Option<Discharge> {
    if records.is_empty() || samples == 0 {
        return None;
    }
    let mut recs = records.to_vec();
    recs.sort_by(|a, b| a.time_s.total_cmp(&b.time_s));
    let total: f64 = recs.iter().map(|r| r.mass_kg).sum();
    let mut mass = vec![vec![0.0; n_classes]; samples];
    let mut time = vec![(0.0, 0.0); samples];
    let mut cum = 0.0;
    for r in &recs {
        let mid = cum + 0.5 * r.mass_kg;
        cum += r.mass_kg;
        let k = ((mid / total * samples as f64) as usize).min(samples - 1);
        mass[k][r.class as usize] += r.mass_kg;
        time[k].0 += r.time_s * r.mass_kg;
        time[k].1 += r.mass_kg;
    }
    let mass_fraction = mass
        .iter()
        .map(|m| {
            let t: f64 = m.iter().sum();
            m.iter().map(|x| if t > 0.0 { x / t } else { 0.0 }).collect()
        })
        .collect();
    Some(Discharge {
        discharged_fraction: (0..samples).map(|k| (k as f64 + 0.5) / samples as f64).collect(),
        classes: classes.to_vec(),
        mass_fraction,
        time_s: time.iter().map(|(a, b)| if *b > 0.0 { a / b } else { 0.0 }).collect(),
    })
}

/// Segregation index: RMS deviation of the finest class's fraction in the outflow from its
/// feed fraction, over the discharge curve (0 = no segregation).
pub fn segregation_index(d: &Discharge, feed: &[f64]) -> f64 {
    let f0 = feed.first().copied().unwrap_or(0.0);
    let n = d.mass_fraction.len().max(1) as f64;
    (d.mass_fraction.iter().map(|row| (row[0] - f0).powi(2)).sum::<f64>() / n).sqrt()
}

/// Flow continuity of a discharge from its exit records: the mean rate in the 20-80% window,
/// the rate's cv over 20 equal bins and over fixed windows of `window_s`, and the stalls (no
/// exit for longer than `stall_threshold_s`). `None` below two records.
pub fn flow_continuity(records: &[DischargeRecord], dt_s: f64, stall_threshold_s: f64, window_s: f64) -> Option<Flow> {
    if records.len() < 2 {
        return None;
    }
    let mut recs = records.to_vec();
    recs.sort_by(|a, b| a.time_s.total_cmp(&b.time_s));
    let total: f64 = recs.iter().map(|r| r.mass_kg).sum();
    let (t20, m20) = first_reaching(&recs, 0.2 * total).map_or((recs[0].time_s, 0.0), |(i, m)| (recs[i].time_s, m));
    let (t80, m80) =
        first_reaching(&recs, 0.8 * total).map_or((recs[recs.len() - 1].time_s, total), |(i, m)| (recs[i].time_s, m));
    let span = (t80 - t20).max(dt_s);
    let mean = (m80 - m20) / span;
    let steady: Vec<&DischargeRecord> = recs.iter().filter(|r| r.time_s > t20 && r.time_s <= t80).collect();
    let cv = binned_cv(&steady, t20, span, 20);
    let windows = (span / window_s).floor() as usize;
    let cv_windows = (windows >= 2).then(|| binned_cv(&steady, t20, windows as f64 * window_s, windows));
    let (window, window_mass) = stall_window(&recs, total);
    let gaps: Vec<f64> = window.windows(2).map(|w| w[1].time_s - w[0].time_s).collect();
    let longest_stall_s = gaps.iter().copied().fold(0.0, f64::max);
    let stalled: Vec<f64> = gaps.iter().copied().filter(|&g| g > stall_threshold_s).collect();
    let duration_s = recs[recs.len() - 1].time_s - recs[0].time_s;
    let stall_window_s = window[window.len() - 1].time_s - window[0].time_s;
    let stall_total_s = stalled.iter().fold(0.0, |a, g| a + g);
    Some(Flow {
        mean,
        cv,
        longest_stall_s,
        mass_kg: total,
        duration_s,
        window_s,
        cv_windows,
        stall_threshold_s,
        stall_window_s,
        stalls: stalled.len(),
        stall_total_s,
        blocked_fraction: if stall_window_s > 0.0 { stall_total_s / stall_window_s } else { 0.0 },
        mean_avalanche_kg: window_mass / (stalled.len() + 1) as f64,
        flow_stopped: false,
    })
}

/// The first of the time-ordered records at which the discharged mass reaches `mass_kg`, and
/// the mass out by then, kg.
fn first_reaching(recs: &[DischargeRecord], mass_kg: f64) -> Option<(usize, f64)> {
    let mut cum = 0.0;
    recs.iter()
        .position(|r| {
            cum += r.mass_kg;
            cum >= mass_kg
        })
        .map(|i| (i, cum))
}

/// The time-ordered records up to the one that brings the discharged mass to
/// [`STALL_WINDOW_FRACTION`] of `total` (at least two), and the mass they carry, kg.
fn stall_window(recs: &[DischargeRecord], total: f64) -> (&[DischargeRecord], f64) {
    let last = first_reaching(recs, STALL_WINDOW_FRACTION * total).map_or(recs.len() - 1, |(i, _)| i.max(1));
    let window = &recs[..=last];
    (window, window.iter().map(|r| r.mass_kg).sum())
}

/// Coefficient of variation of the mass in `nb` equal bins of `span` seconds from `t0`
/// (records past the last bin are left out).
fn binned_cv(recs: &[&DischargeRecord], t0: f64, span: f64, nb: usize) -> f64 {
    let mut bins = vec![0.0; nb];
    for r in recs {
        let k = ((r.time_s - t0) / span * nb as f64) as usize;
        if k < nb {
            bins[k] += r.mass_kg;
        } else if k == nb && r.time_s - t0 <= span {
            bins[nb - 1] += r.mass_kg;
        }
    }
    let avg = bins.iter().sum::<f64>() / nb as f64;
    let var = bins.iter().map(|b| (b - avg).powi(2)).sum::<f64>() / nb as f64;
    if avg > 0.0 {
        var.sqrt() / avg
    } else {
        0.0
    }
}

/// Bulk density of a settled bed and the column it was measured in.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct BulkDensity {
    /// Particle mass per column volume, kg/m³.
    pub kg_per_m3: f64,
    /// Particle volume (equivalent-volume spheres) per column volume.
    pub solid_fraction: f64,
    /// Radius of the column about the z axis, m.
    pub column_radius_m: f64,
    /// Lower end of the column, m.
    pub z_min_m: f64,
    /// Upper end of the column, m.
    pub z_max_m: f64,
    /// Particles with centres in the column.
    pub particles: usize,
}

/// Bulk density of a settled bed: particle mass with centres in a central column about the z
/// axis of 0.3 times the bed's radial extent, between two largest diameters above the column's
/// lowest particle and below its top minus the drop of a 35° heap over the column radius (so
/// that neither the floor's nor the free surface's loose layer counts). `None` below 50
/// particles or when that leaves less than one largest diameter of height.
pub fn bulk_density(frame: &Frame) -> Option<BulkDensity> {
    if frame.len() < 50 {
        return None;
    }
    let d_max = 2.0 * frame.radius_m.iter().copied().fold(0.0, f64::max);
    let rho = |x: &[f64; 3]| (x[0] * x[0] + x[1] * x[1]).sqrt();
    let r_ext = frame.position_m.iter().map(rho).fold(0.0, f64::max);
    let rc = 0.3 * r_ext;
    let col: Vec<usize> = (0..frame.len()).filter(|&i| rho(&frame.position_m[i]) < rc).collect();
    let z_lo = col.iter().map(|&i| frame.position_m[i][2]).fold(f64::INFINITY, f64::min) + 2.0 * d_max;
    let z_hi = col.iter().map(|&i| frame.position_m[i][2]).fold(f64::NEG_INFINITY, f64::max)
        - rc * 35f64.to_radians().tan()
        - 2.0 * d_max;
    if z_hi <= z_lo + d_max {
        return None;
    }
    let inside: Vec<usize> =
        col.into_iter().filter(|&i| frame.position_m[i][2] >= z_lo && frame.position_m[i][2] < z_hi).collect();
    let m: f64 = inside.iter().map(|&i| frame.mass_kg[i]).sum();
    let v: f64 = inside.iter().map(|&i| 4.0 / 3.0 * std::f64::consts::PI * frame.radius_m[i].powi(3)).sum();
    let column_m3 = std::f64::consts::PI * rc * rc * (z_hi - z_lo);
    Some(BulkDensity {
        kg_per_m3: m / column_m3,
        solid_fraction: v / column_m3,
        column_radius_m: rc,
        z_min_m: z_lo,
        z_max_m: z_hi,
        particles: inside.len(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn discharge_curve_splits_mass_equally_in_order() {
        let recs: Vec<DischargeRecord> = (0..100)
            .map(|k| DischargeRecord { time_s: k as f64, class: if k < 50 { 0 } else { 1 }, mass_kg: 1.0 })
            .collect();
        let d = discharge_curve(&recs, 2, 4, &["a".into(), "b".into()]).unwrap();
        assert_eq!(d.mass_fraction, vec![vec![1.0, 0.0], vec![1.0, 0.0], vec![0.0, 1.0], vec![0.0, 1.0]]);
        assert!((segregation_index(&d, &[0.5, 0.5]) - 0.5).abs() < 1e-12);
        let f = flow_continuity(&recs, 1e-3, STALL_THRESHOLD_S, 10.0).unwrap();
        assert!((f.mean - 1.0).abs() < 0.05 && f.longest_stall_s == 1.0);
        // One exit a second: every gap up to the 95th kilogram is a stall of 1 s at a 20 ms
        // threshold.
        assert_eq!((f.stalls, f.stall_total_s, f.stall_window_s), (94, 94.0, 94.0));
        assert!((f.blocked_fraction - 1.0).abs() < 1e-12 && (f.mean_avalanche_kg - 1.0).abs() < 1e-12);
    }

    #[test]
    fn stalls_are_gaps_above_the_threshold_and_the_window_cv_sees_intermittency() {
        // 1 g every ms for 0.2 s, a 100 ms gap, 0.2 s of flow, a 15 ms gap (below 20 ms), 0.2 s.
        let mut t = 0.0;
        let mut recs = vec![];
        for (k, gap) in [(0, 0.1), (1, 0.015), (2, 0.0)] {
            for _ in 0..200 {
                recs.push(DischargeRecord { time_s: t, class: k, mass_kg: 1e-3 });
                t += 1e-3;
            }
            t += gap;
        }
        let f = flow_continuity(&recs, 1e-5, STALL_THRESHOLD_S, RATE_WINDOW_S).unwrap();
        assert_eq!(f.stalls, 1);
        assert!((f.stall_total_s - 0.101).abs() < 1e-9 && (f.longest_stall_s - 0.101).abs() < 1e-9, "{f:?}");
        // The window ends at the 570th gram, 0.569 + 0.115 s after the first.
        assert!((f.stall_window_s - 0.684).abs() < 1e-9, "{f:?}");
        assert!((f.blocked_fraction - 0.101 / 0.684).abs() < 1e-9);
        assert!((f.mean_avalanche_kg - 0.285).abs() < 1e-12);
        // The 20-80% window (0.12 to 0.60 s) holds the 100 ms gap: two of its 50 ms windows are
        // (nearly) empty, so the rate varies over windows; steady flow would give 0.
        assert!(f.cv_windows.unwrap() > 0.3, "{f:?}");
        let steady: Vec<DischargeRecord> =
            (0..600).map(|k| DischargeRecord { time_s: k as f64 * 1e-3, class: 0, mass_kg: 1e-3 }).collect();
        let g = flow_continuity(&steady, 1e-5, STALL_THRESHOLD_S, RATE_WINDOW_S).unwrap();
        assert_eq!(g.stalls, 0);
        assert!(g.cv_windows.unwrap() < 0.05, "{g:?}");
    }

    #[test]
    fn a_grain_that_leaves_after_the_heel_is_not_a_blocked_orifice() {
        // 600 g out in steady flow, then one last grain a second later (rolling round the cone).
        let mut recs: Vec<DischargeRecord> =
            (0..600).map(|k| DischargeRecord { time_s: k as f64 * 1e-3, class: 0, mass_kg: 1e-3 }).collect();
        recs.push(DischargeRecord { time_s: 1.6, class: 0, mass_kg: 1e-3 });
        let f = flow_continuity(&recs, 1e-5, STALL_THRESHOLD_S, RATE_WINDOW_S).unwrap();
        assert_eq!((f.stalls, f.blocked_fraction), (0, 0.0), "{f:?}");
        assert!(f.longest_stall_s < 1.1e-3 && (f.duration_s - 1.6).abs() < 1e-12, "{f:?}");
        // A stall inside the window still counts: the same flow with 50 ms of nothing midway.
        for r in recs.iter_mut().skip(300) {
            r.time_s += 0.05;
        }
        let g = flow_continuity(&recs, 1e-5, STALL_THRESHOLD_S, RATE_WINDOW_S).unwrap();
        assert_eq!(g.stalls, 1, "{g:?}");
        assert!((g.longest_stall_s - 0.051).abs() < 1e-9, "{g:?}");
    }
}
