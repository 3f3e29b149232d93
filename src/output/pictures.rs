//! The pictures of one run (`plots/` of its folder): the size mix of the outflow, the radial
//! profile and the top surface after filling, and the discharge rate over time, each as PNG
//! and SVG through [`super::plot`].

use super::plot::{self, Chart, Series};
use super::summary::{Sample, StageKind, Summary};
use super::OutputError;
use crate::measure::{Discharge, Radial};
use std::path::Path;

/// Writes the pictures of a run into `dir/plots/` (PNG and SVG): the discharge segregation
/// curve, the radial profile and top surface after filling, and the discharge rate over time.
/// `feed` is each class's mass fraction in the feed, drawn as a dashed level.
pub fn write_pictures(dir: &Path, s: &Summary, samples: &[Sample], feed: &[f64]) -> Result<(), OutputError> {
    let dir = dir.join("plots");
    std::fs::create_dir_all(&dir).map_err(|e| OutputError::Write { path: dir.clone(), reason: e.to_string() })?;
    if let Some(d) = &s.discharge {
        plot::write(&discharge_chart(&s.scene, d, feed), &dir, "discharge")?;
    }
    if let Some(r) = &s.radial {
        let (radial, surface) = radial_charts(&s.scene, r, feed);
        plot::write(&radial, &dir, "radial")?;
        plot::write(&surface, &dir, "surface")?;
    }
    if s.discharge.is_some() && samples.len() > 2 {
        plot::write(&rate_chart(s, samples), &dir, "discharge_rate")?;
    }
    Ok(())
}

/// A solid line in the colour of its position.
fn line(label: String, x: Vec<f64>, y: Vec<f64>) -> Series {
    Series { label, x, y, dashed: false, color: None, band: None }
}

/// A dashed level `y` from `x0` to `x1`, in colour `color` (default: its position).
fn level(label: String, y: f64, x0: f64, x1: f64, color: Option<usize>) -> Series {
    Series { label, x: vec![x0, x1], y: vec![y, y], dashed: true, color, band: None }
}

/// Each class's line of `rows` (one row of class fractions per abscissa), then its feed level.
fn class_lines(classes: &[String], x: &[f64], rows: &[Vec<f64>], feed: &[f64], x1: f64) -> Vec<Series> {
    let mut series: Vec<Series> = classes
        .iter()
        .enumerate()
        .map(|(c, name)| line(name.clone(), x.to_vec(), rows.iter().map(|row| row[c]).collect()))
        .collect();
    // The feed of class c, dashed, in class c's colour.
    series.extend(
        classes.iter().zip(feed).enumerate().map(|(c, (name, f))| level(format!("{name} feed"), *f, 0.0, x1, Some(c))),
    );
    series
}

/// The size mix of the outflow against the discharged fraction.
fn discharge_chart(scene: &str, d: &Discharge, feed: &[f64]) -> Chart {
    Chart {
        title: format!("{scene}: size mix of the outflow"),
        x_label: "discharged mass fraction (-)".into(),
        y_label: "class mass fraction in sample (-)".into(),
        series: class_lines(&d.classes, &d.discharged_fraction, &d.mass_fraction, feed, 1.0),
        y_range: Some((0.0, 1.0)),
    }
}

/// The radial size distribution and the top surface after filling, over the annuli's centres.
fn radial_charts(scene: &str, r: &Radial, feed: &[f64]) -> (Chart, Chart) {
    let mid: Vec<f64> = (0..r.r_outer.len())
        .map(|b| {
            let inner = if b == 0 { 0.0 } else { r.r_outer[b - 1] };
            0.5 * (inner + r.r_outer[b])
        })
        .collect();
    let x1 = r.r_outer.last().copied().unwrap_or(1.0);
    let radial = Chart {
        title: format!("{scene}: radial size distribution after filling"),
        x_label: "radius, annulus centre (m)".into(),
        y_label: "class mass fraction (-)".into(),
        series: class_lines(&r.classes, &mid, &r.mass_fraction, feed, x1),
        y_range: Some((0.0, 1.0)),
    };
    let surface = Chart {
        title: format!("{scene}: top surface after filling"),
        x_label: "radius (m)".into(),
        y_label: "height of the highest particle top (m)".into(),
        series: vec![line("top surface".into(), mid, r.surface_height_m.clone())],
        y_range: None,
    };
    (radial, surface)
}

/// The outflow rate between consecutive samples of the discharge stages (zero before the gate
/// opens, so those are left out), with the mean rate over 20-80% of the discharge.
fn rate_chart(s: &Summary, samples: &[Sample]) -> Chart {
    let (mut t, mut w) = (vec![], vec![]);
    let discharging: Vec<usize> =
        s.stages.iter().enumerate().filter(|(_, st)| st.kind == StageKind::Discharge).map(|(k, _)| k).collect();
    for p in samples.windows(2) {
        let dt = p[1].time_s - p[0].time_s;
        if dt > 0.0 && p[1].stage == p[0].stage && discharging.contains(&p[0].stage) {
            t.push(0.5 * (p[0].time_s + p[1].time_s));
            w.push((p[1].discharged_mass_kg - p[0].discharged_mass_kg) / dt);
        }
    }
    let mut series = vec![line("outflow".into(), t.clone(), w)];
    if let (Some(f), Some(&a), Some(&b)) = (&s.discharge_rate, t.first(), t.last()) {
        series.push(level("mean 20-80%".into(), f.mean, a, b, None));
    }
    Chart {
        title: format!("{}: discharge rate", s.scene),
        x_label: "time (s)".into(),
        y_label: "mass flow rate (kg/s)".into(),
        series,
        y_range: None,
    }
}
