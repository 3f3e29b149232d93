//! The comparison as text, CSV and pictures: the table of means with their 95% confidence
//! intervals, each variant's verdicts against its reference, `compare.csv` (one line per
//! variant and figure, every seed's value included), and the overlay pictures of the finest
//! class's discharge curve and radial profile, each variant's mean with a band of one standard
//! deviation over its seeds.

use super::figures::{Row, FIGURES};
use crate::measure::stats::{Sample, ALPHA};
use crate::output::summary::Summary;
use crate::study::StudyError;
use serde::Serialize;
use std::path::Path;

/// Figures of the summary table (indices into [`FIGURES`]) and their decimals.
const TABLE: [(usize, usize); 8] = [(0, 4), (1, 3), (2, 3), (3, 4), (4, 4), (6, 3), (7, 1), (13, 1)];

fn pm(s: &Sample, p: usize) -> String {
    match (s.mean.is_finite(), s.ci95.is_finite()) {
        (false, _) => "-".into(),
        // + 0.0 turns a negative zero into zero.
        (true, false) => format!("{:.p$}", s.mean + 0.0),
        (true, true) => format!("{:.p$} ± {:.p$}", s.mean + 0.0, s.ci95),
    }
}

fn num(x: f64, p: usize) -> String {
    if x.is_finite() {
        format!("{:.p$}", x + 0.0)
    } else {
        "-".into()
    }
}

/// The table as text: one line per variant (means ± 95% CI), then each variant's verdicts.
pub fn table(rows: &[Row]) -> String {
    let seeds: Vec<String> = rows.first().map_or(vec![], |r| r.seeds.iter().map(|s| s.seed.to_string()).collect());
    let mut s = format!(
        "{} seeds per variant (scene seeds {}); mean ± half-width of the 95% confidence interval (Student t)\n",
        seeds.len(),
        seeds.join(", ")
    );
    s += &format!("{:<26} {:>7} {:>9}", "variant", "engine", "particles");
    for (f, _) in TABLE {
        s += &format!(" {:>19}", short(FIGURES[f].0));
    }
    s += "\n";
    for r in rows {
        let particles = r.seeds.iter().find(|x| x.error.is_none()).map_or(0, |x| x.particles);
        s += &format!("{:<26} {:>7} {:>9}", r.variant, r.engine, particles);
        for (f, p) in TABLE {
            s += &format!(" {:>19}", pm(&r.figures[f].sample, p));
        }
        s += "\n";
    }
    for r in rows {
        for (seed, e) in r.failures() {
            s += &format!("{} seed {seed} FAILED: {}\n", r.variant, e.replace('\n', " "));
        }
    }
    for r in rows.iter().filter(|r| r.figures.iter().any(|f| f.vs_reference.is_some())) {
        s += &format!(
            "\n{} against {} (Welch's t-test, two-sided: \"differs\" when p < {ALPHA}; g = Hedges' g)\n",
            r.variant, r.reference
        );
        s += &format!(
            "  {:<32} {:>21} {:>21} {:>11} {:>7} {:>7}  {}\n",
            "figure", "variant", "reference", "difference", "p", "g", "verdict"
        );
        let reference = rows.iter().find(|x| x.variant == r.reference);
        for (f, fig) in r.figures.iter().enumerate() {
            let Some(d) = &fig.vs_reference else { continue };
            let p = if fig.unit == "count" || fig.unit == "0/1" { 2 } else { 4 };
            let theirs = reference.map_or("-".into(), |x| pm(&x.figures[f].sample, p));
            s += &format!(
                "  {:<32} {:>21} {:>21} {:>11} {:>7} {:>7}  {}\n",
                format!("{} ({})", fig.figure, fig.unit),
                pm(&fig.sample, p),
                theirs,
                num(d.difference, p),
                num(d.p, 3),
                num(d.effect_size, 2),
                d.verdict
            );
        }
    }
    s
}

fn short(name: &str) -> &str {
    match name {
        "segregation index" => "seg. index",
        "fines at centre" => "fines centre",
        "fines at wall" => "fines wall",
        "discharge RMS vs reference" => "discharge RMS",
        "mean rate 20-80%" => "rate kg/s",
        "rate cv, fixed windows" => "rate cv (windows)",
        "wall time" => "wall s",
        other => other,
    }
}

/// One line of `compare.csv`.
#[derive(Serialize)]
struct CsvLine<'a> {
    variant: &'a str,
    engine: &'a str,
    reference: &'a str,
    figure: &'a str,
    unit: &'a str,
    seeds: String,
    n: usize,
    mean: f64,
    sd: f64,
    ci95: f64,
    test: &'a str,
    difference: Option<f64>,
    t: Option<f64>,
    df: Option<f64>,
    p: Option<f64>,
    effect_size_hedges_g: Option<f64>,
    verdict: &'a str,
    values: String,
    errors: String,
}

/// `compare.csv`: one line per variant and figure, with every seed's value (`;`-separated, in
/// the order of `seeds`) and the failures of the variant's seeds.
pub fn csv(rows: &[Row]) -> Result<String, StudyError> {
    let mut w = csv::Writer::from_writer(vec![]);
    for r in rows {
        let seeds: Vec<String> = r.seeds.iter().map(|s| s.seed.to_string()).collect();
        let errors: Vec<String> = r.failures().iter().map(|(k, e)| format!("seed {k}: {e}")).collect();
        for f in &r.figures {
            let d = f.vs_reference.as_ref();
            let fin = |x: f64| x.is_finite().then_some(x);
            w.serialize(CsvLine {
                variant: &r.variant,
                engine: &r.engine,
                reference: &r.reference,
                figure: &f.figure,
                unit: &f.unit,
                seeds: seeds.join(";"),
                n: f.sample.n,
                mean: f.sample.mean,
                sd: f.sample.sd,
                ci95: f.sample.ci95,
                test: d.map_or("", |d| d.test.as_str()),
                difference: d.and_then(|d| fin(d.difference)),
                t: d.and_then(|d| fin(d.t)),
                df: d.and_then(|d| fin(d.df)),
                p: d.and_then(|d| fin(d.p)),
                effect_size_hedges_g: d.and_then(|d| fin(d.effect_size)),
                verdict: d.map_or("reference", |d| d.verdict.as_str()),
                values: f.sample.values.iter().map(|v| format!("{v:e}")).collect::<Vec<_>>().join(";"),
                errors: errors.join(" | ").replace('\n', " "),
            })?;
        }
    }
    let bytes = w.into_inner().map_err(|e| csv::Error::from(e.into_error()))?;
    Ok(String::from_utf8(bytes).expect("CSV of UTF-8 strings is UTF-8"))
}

/// A curve: abscissae and ordinates.
type Curve = (Vec<f64>, Vec<f64>);

/// A mean curve with its band: abscissae, means, and (mean - sd, mean + sd) at each.
type Banded = (Vec<f64>, Vec<f64>, Vec<(f64, f64)>);

/// Mean and standard deviation over curves at the first curve's abscissae (linear
/// interpolation in the others).
fn mean_band(curves: &[Curve]) -> Option<Banded> {
    let (x0, _) = curves.first()?;
    let at = |(xs, ys): &Curve, x: f64| super::interp_xy(xs, ys, x);
    let (mut mean, mut band) = (vec![], vec![]);
    for &x in x0 {
        let v: Vec<f64> = curves.iter().map(|c| at(c, x)).collect();
        let s = crate::measure::stats::sample(&v);
        let sd = if s.sd.is_finite() { s.sd } else { 0.0 };
        mean.push(s.mean);
        band.push((s.mean - sd, s.mean + sd));
    }
    Some((x0.clone(), mean, band))
}

/// The seeds per variant as text: "3", or "2-3" when some failed.
fn seeds(sums: &[Vec<Summary>]) -> String {
    let lo = sums.iter().map(Vec::len).min().unwrap_or(0);
    let hi = sums.iter().map(Vec::len).max().unwrap_or(0);
    if lo == hi {
        lo.to_string()
    } else {
        format!("{lo}-{hi}")
    }
}

/// The overlay pictures: the finest class's discharge curve and radial profile per variant, the
/// mean over its seeds with a band of one standard deviation (`compare_discharge` and
/// `compare_radial`, SVG and PNG).
pub fn write_overlays(dir: &Path, rows: &[Row], sums: &[Vec<Summary>]) -> Result<(), StudyError> {
    use crate::output::plot::{write, Chart, Series};
    let fines = sums.iter().flatten().find_map(|s| s.discharge.as_ref().map(|d| d.classes[0].clone()));
    let fines = fines.unwrap_or_default();
    let series = |f: &dyn Fn(&Summary) -> Option<Curve>| -> Vec<Series> {
        rows.iter()
            .zip(sums)
            .filter_map(|(r, runs)| {
                let curves: Vec<Curve> = runs.iter().filter_map(f).collect();
                let (x, y, band) = mean_band(&curves)?;
                Some(Series { label: r.variant.clone(), x, y, dashed: false, color: None, band: Some(band) })
            })
            .collect()
    };
    let discharge = Chart {
        title: format!("outflow: {fines} mass fraction, mean ± 1 sd over {} seeds", seeds(sums)),
        x_label: "discharged mass fraction (-)".into(),
        y_label: format!("{fines} mass fraction in sample (-)"),
        series: series(&|s| {
            s.discharge
                .as_ref()
                .map(|d| (d.discharged_fraction.clone(), d.mass_fraction.iter().map(|r| r[0]).collect()))
        }),
        y_range: Some((0.0, 1.0)),
    };
    write(&discharge, dir, "compare_discharge")?;
    let radial = Chart {
        title: format!("after filling: {fines} across the bin, mean ± 1 sd over {} seeds", seeds(sums)),
        x_label: "radius, outer edge of the annulus (m)".into(),
        y_label: format!("{fines} mass fraction (-)"),
        series: series(&|s| {
            s.radial.as_ref().map(|r| (r.r_outer.clone(), r.mass_fraction.iter().map(|row| row[0]).collect()))
        }),
        y_range: Some((0.0, 1.0)),
    };
    Ok(write(&radial, dir, "compare_radial")?)
}
