//! The tradeoff as text, CSV and a picture: the table, `tradeoff.csv` (the rows through the
//! csv crate) and the cost-versus-error picture with each family's Pareto front.

use super::{Family, Knob, TradeRow};
use crate::study::StudyError;
use std::path::Path;

/// Marks the rows that no row of the same family beats on both wall time and discharge RMS
/// (the noise-floor row is a measure of scatter, not a setting: never marked, never counted).
pub fn mark_pareto(rows: &mut [TradeRow]) {
    let pts: Vec<Option<(f64, f64, Family)>> = rows
        .iter()
        .map(|r| {
            r.discharge_rms.filter(|_| r.error.is_none() && r.knob != Knob::Noise).map(|e| (r.wall_time_s, e, r.family))
        })
        .collect();
    for (i, r) in rows.iter_mut().enumerate() {
        let Some((t, e, fam)) = &pts[i] else { continue };
        r.pareto = !pts.iter().enumerate().any(|(j, p)| {
            p.as_ref().is_some_and(|(t2, e2, f2)| j != i && f2 == fam && t2 <= t && e2 <= e && (t2 < t || e2 < e))
        });
    }
}

/// The table as text.
pub fn table(rows: &[TradeRow]) -> String {
    let opt = |x: Option<f64>, p: usize| x.map_or("-".to_string(), |v| format!("{v:.p$}"));
    let mut s = format!(
        "{:<24} {:>6} {:>7} {:>10} {:>9} {:>9} {:>10} {:>7} {:>9} {:>9} {:>8} {:>8}  {}\n",
        "variant",
        "family",
        "engine",
        "dt s",
        "particles",
        "wall s",
        "p-steps/s",
        "seg idx",
        "rate kg/s",
        "disch RMS",
        "d seg",
        "d rate",
        "pareto"
    );
    for r in rows {
        if let Some(e) = &r.error {
            s += &format!("{:<24} {:>6} {:>7} FAILED: {}\n", r.variant, r.family, r.engine, e.replace('\n', " "));
            continue;
        }
        s += &format!(
            "{:<24} {:>6} {:>7} {:>10.3e} {:>9} {:>9.1} {:>10.3e} {:>7} {:>9} {:>9} {:>8} {:>8}  {}\n",
            r.variant,
            r.family,
            r.engine,
            r.dt_s,
            r.particles,
            r.wall_time_s,
            r.particle_steps_per_second,
            opt(r.segregation_index, 4),
            opt(r.discharge_rate_kg_per_s, 4),
            opt(r.discharge_rms, 4),
            opt(r.segregation_diff, 4),
            r.rate_rel_diff.map_or("-".into(), |x| format!("{:.1}%", 100.0 * x)),
            if r.pareto { "*" } else { "" }
        );
    }
    s
}

/// `tradeoff.csv`: one line per row, every field of [`TradeRow`].
pub fn csv(rows: &[TradeRow]) -> Result<String, StudyError> {
    let mut w = csv::Writer::from_writer(vec![]);
    for r in rows {
        let mut r = r.clone();
        r.error = r.error.map(|e| e.replace('\n', " "));
        w.serialize(&r)?;
    }
    let bytes = w.into_inner().map_err(|e| csv::Error::from(e.into_error()))?;
    Ok(String::from_utf8(bytes).expect("CSV of UTF-8 strings is UTF-8"))
}

/// The cost-versus-error picture (`tradeoff.svg` / `.png`): one point per variant, wall time
/// (log scale) against discharge-curve RMS, Pareto variants starred and each family's Pareto
/// front dashed.
pub fn write_picture(dir: &Path, rows: &[TradeRow]) -> Result<(), StudyError> {
    use crate::output::plot::{write, Chart, Series};
    let ok: Vec<&TradeRow> =
        rows.iter().filter(|r| r.error.is_none() && r.discharge_rms.is_some() && r.wall_time_s > 0.0).collect();
    let (noise, ok): (Vec<&TradeRow>, Vec<&TradeRow>) = ok.into_iter().partition(|r| r.knob == Knob::Noise);
    let xs: Vec<f64> = ok.iter().map(|r| r.wall_time_s.log10()).collect();
    let (x0, x1) =
        (xs.iter().copied().fold(f64::INFINITY, f64::min), xs.iter().copied().fold(f64::NEG_INFINITY, f64::max));
    let mut series: Vec<Series> = ok
        .iter()
        .enumerate()
        .map(|(k, r)| Series {
            label: format!("{}{}", r.variant, if r.pareto { " *" } else { "" }),
            x: vec![r.wall_time_s.log10()],
            y: vec![r.discharge_rms.unwrap_or(f64::NAN)],
            dashed: false,
            color: Some(k),
            band: None,
        })
        .collect();
    for fam in [Family::Sphere, Family::Hull, Family::Contact, Family::Reuse, Family::Overlap] {
        let mut front: Vec<(f64, f64)> = ok
            .iter()
            .filter(|r| r.pareto && r.family == fam)
            .map(|r| (r.wall_time_s.log10(), r.discharge_rms.unwrap_or(f64::NAN)))
            .collect();
        front.sort_by(|a, b| a.0.total_cmp(&b.0));
        if front.len() > 1 {
            series.push(Series {
                label: format!("Pareto front ({fam})"),
                x: front.iter().map(|p| p.0).collect(),
                y: front.iter().map(|p| p.1).collect(),
                dashed: true,
                color: Some(if fam == Family::Sphere { 0 } else { 1 }),
                band: None,
            });
        }
    }
    // The spheres' noise floor as a level (the mean over their reseeded references): errors near
    // it are chance. The reuse family's reseeds, hulls, stay in their own rows.
    let floor: Vec<f64> = noise.iter().filter(|r| r.family == Family::Sphere).filter_map(|r| r.discharge_rms).collect();
    if x1 > x0 && !floor.is_empty() {
        let e = floor.iter().sum::<f64>() / floor.len() as f64;
        series.push(Series {
            label: format!("noise floor (spheres, {} reseeds)", floor.len()),
            x: vec![x0, x1],
            y: vec![e, e],
            dashed: true,
            color: Some(7),
            band: None,
        });
    }
    let chart = Chart {
        title: "what accuracy costs: error against the family's reference".into(),
        x_label: "wall time, log10 of s".into(),
        y_label: "discharge-curve RMS difference (-)".into(),
        series,
        y_range: None,
    };
    Ok(write(&chart, dir, "tradeoff")?)
}
