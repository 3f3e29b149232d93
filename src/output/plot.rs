//! Pictures: line charts written as SVG (axes, ticks, units, legend), and the same picture as
//! PNG rendered by resvg with the bundled DejaVu Sans, so no system font is needed.

use super::{write_atomic, OutputError};
use std::fmt::Write as _;
use std::path::Path;

/// The font every picture uses, bundled (see `assets/fonts/LICENSE-DejaVu.txt`).
static FONT: &[u8] = include_bytes!("../../assets/fonts/DejaVuSans.ttf");

const W: f64 = 760.0;
const H: f64 = 480.0;
const LEFT: f64 = 80.0;
const RIGHT: f64 = 190.0;
const TOP: f64 = 46.0;
const BOTTOM: f64 = 62.0;
/// Legend: its line starts this far right of the plot, px.
const LEGEND_GAP: f64 = 14.0;
/// Legend: its text starts this far right of the line's start, px (the line is 26 px long).
const LEGEND_TEXT: f64 = 32.0;
const COLORS: [&str; 8] = ["#1f77b4", "#d62728", "#2ca02c", "#ff7f0e", "#9467bd", "#8c564b", "#e377c2", "#17becf"];

/// One curve.
#[derive(Debug, Clone)]
pub struct Series {
    /// Legend text.
    pub label: String,
    /// Abscissae.
    pub x: Vec<f64>,
    /// Ordinates.
    pub y: Vec<f64>,
    /// Dashed line (e.g. a reference value).
    pub dashed: bool,
    /// Colour index (default: the series' position).
    pub color: Option<usize>,
    /// A shaded band (low, high) at each abscissa, e.g. one standard deviation over seeds.
    pub band: Option<Vec<(f64, f64)>>,
}

/// A line chart.
#[derive(Debug, Clone, Default)]
pub struct Chart {
    /// Title.
    pub title: String,
    /// x-axis label with unit.
    pub x_label: String,
    /// y-axis label with unit.
    pub y_label: String,
    /// Curves.
    pub series: Vec<Series>,
    /// Fixed y range, else from the data.
    pub y_range: Option<(f64, f64)>,
}

fn nice_step(span: f64) -> f64 {
    let raw = span / 5.0;
    let mag = 10f64.powf(raw.log10().floor());
    let f = raw / mag;
    mag * if f < 1.5 {
        1.0
    } else if f < 3.5 {
        2.0
    } else if f < 7.5 {
        5.0
    } else {
        10.0
    }
}

fn range(vals: impl Iterator<Item = f64>) -> (f64, f64) {
    let (lo, hi) =
        vals.filter(|v| v.is_finite()).fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| (a.min(v), b.max(v)));
    if !lo.is_finite() {
        return (0.0, 1.0);
    }
    if hi - lo < 1e-300 {
        return (lo - 0.5 * lo.abs().max(1.0), hi + 0.5 * hi.abs().max(1.0));
    }
    let pad = 0.05 * (hi - lo);
    (lo - pad, hi + pad)
}

fn esc(s: &str) -> String {
    s.replace('&', "&amp;").replace('<', "&lt;").replace('>', "&gt;")
}

fn fmt_tick(v: f64, step: f64) -> String {
    if v.abs() < 1e-12 * step.max(1e-300) {
        return "0".into();
    }
    if step >= 1.0 && v.abs() < 1e6 {
        format!("{v:.0}")
    } else if step >= 1e-3 && v.abs() < 1e6 {
        let d = (-step.log10().floor()) as usize;
        format!("{v:.d$}")
    } else {
        format!("{v:.1e}")
    }
}

/// The chart as SVG text.
pub fn svg(c: &Chart) -> String {
    let (x0, x1) = range(c.series.iter().flat_map(|s| s.x.iter().copied()));
    let (y0, y1) = c.y_range.unwrap_or_else(|| range(c.series.iter().flat_map(|s| s.y.iter().copied())));
    let fr = Frame { x0, x1, y0, y1, pw: W - LEFT - RIGHT, ph: H - TOP - BOTTOM };
    let (pw, ph) = (fr.pw, fr.ph);
    // The legend sits right of the plot: the picture widens for long labels (13 px DejaVu Sans
    // is at most 8 px a character) instead of cutting them.
    let longest = c.series.iter().map(|s| s.label.chars().count()).max().unwrap_or(0) as f64;
    let w = W.max(LEFT + pw + LEGEND_GAP + LEGEND_TEXT + 8.0 * longest + 8.0).ceil();
    let mut o = String::new();
    let _ = write!(
        o,
        r#"<svg xmlns="http://www.w3.org/2000/svg" width="{w}" height="{H}" viewBox="0 0 {w} {H}" font-family="DejaVu Sans" font-size="13">"#
    );
    let _ = write!(o, r#"<rect width="{w}" height="{H}" fill="white"/>"#);
    let _ = write!(
        o,
        r#"<text x="{}" y="26" font-size="16" text-anchor="middle">{}</text>"#,
        LEFT + pw / 2.0,
        esc(&c.title)
    );
    ticks(&mut o, &fr);
    let _ = write!(o, r#"<rect x="{LEFT}" y="{TOP}" width="{pw}" height="{ph}" fill="none" stroke="black"/>"#);
    let _ =
        write!(o, r#"<text x="{}" y="{}" text-anchor="middle">{}</text>"#, LEFT + pw / 2.0, H - 16.0, esc(&c.x_label));
    let _ = write!(
        o,
        r#"<text transform="translate(22 {}) rotate(-90)" text-anchor="middle">{}</text>"#,
        TOP + ph / 2.0,
        esc(&c.y_label)
    );
    for (k, s) in c.series.iter().enumerate() {
        curve(&mut o, &fr, s, k);
    }
    o.push_str("</svg>");
    o
}

/// The plot area (px) and the data ranges it shows.
struct Frame {
    x0: f64,
    x1: f64,
    y0: f64,
    y1: f64,
    /// Plot width, px.
    pw: f64,
    /// Plot height, px.
    ph: f64,
}

impl Frame {
    /// The picture abscissa of `x`, px.
    fn px(&self, x: f64) -> f64 {
        LEFT + (x - self.x0) / (self.x1 - self.x0) * self.pw
    }

    /// The picture ordinate of `y`, px (down from the top).
    fn py(&self, y: f64) -> f64 {
        TOP + (1.0 - (y - self.y0) / (self.y1 - self.y0)) * self.ph
    }
}

/// Grid lines and tick labels of both axes.
fn ticks(o: &mut String, f: &Frame) {
    for (axis, (a, b)) in [("x", (f.x0, f.x1)), ("y", (f.y0, f.y1))] {
        let step = nice_step(b - a);
        let mut t = (a / step).ceil() * step;
        while t <= b + 1e-9 * step {
            let label = fmt_tick(t, step);
            if axis == "x" {
                let x = f.px(t);
                let _ = write!(
                    o,
                    r##"<line x1="{x:.1}" y1="{TOP}" x2="{x:.1}" y2="{:.1}" stroke="#e6e6e6"/><text x="{x:.1}" y="{:.1}" text-anchor="middle">{label}</text>"##,
                    TOP + f.ph,
                    TOP + f.ph + 18.0
                );
            } else {
                let y = f.py(t);
                let _ = write!(
                    o,
                    r##"<line x1="{LEFT}" y1="{y:.1}" x2="{:.1}" y2="{y:.1}" stroke="#e6e6e6"/><text x="{:.1}" y="{:.1}" text-anchor="end">{label}</text>"##,
                    LEFT + f.pw,
                    LEFT - 6.0,
                    y + 4.0
                );
            }
            t += step;
        }
    }
}

/// Series `s` (the `k`-th): its band, line, markers (solid lines of at most 40 points) and
/// legend entry.
fn curve(o: &mut String, f: &Frame, s: &Series, k: usize) {
    let color = COLORS[s.color.unwrap_or(k) % COLORS.len()];
    if let Some(band) = &s.band {
        let edge: Vec<(f64, f64)> = s.x.iter().zip(band).map(|(x, b)| (*x, b.1)).collect();
        let back = s.x.iter().zip(band).rev().map(|(x, b)| (*x, b.0));
        let pts: Vec<String> = edge
            .into_iter()
            .chain(back)
            .filter(|(x, y)| x.is_finite() && y.is_finite())
            .map(|(x, y)| format!("{:.2},{:.2}", f.px(x), f.py(y.clamp(f.y0, f.y1))))
            .collect();
        let _ = write!(o, r#"<polygon points="{}" fill="{color}" fill-opacity="0.18" stroke="none"/>"#, pts.join(" "));
    }
    let pts: Vec<String> =
        s.x.iter()
            .zip(&s.y)
            .filter(|(x, y)| x.is_finite() && y.is_finite())
            .map(|(x, y)| format!("{:.2},{:.2}", f.px(*x), f.py(*y)))
            .collect();
    let dash = if s.dashed { r#" stroke-dasharray="6 4""# } else { "" };
    let _ = write!(o, r#"<polyline points="{}" fill="none" stroke="{color}" stroke-width="2"{dash}/>"#, pts.join(" "));
    if !s.dashed && s.x.len() <= 40 {
        for p in &pts {
            let (cx, cy) = p.split_once(',').unwrap_or(("0", "0"));
            let _ = write!(o, r#"<circle cx="{cx}" cy="{cy}" r="3" fill="{color}"/>"#);
        }
    }
    let ly = TOP + 16.0 + 22.0 * k as f64;
    let lx = LEFT + f.pw + LEGEND_GAP;
    let _ = write!(
        o,
        r#"<line x1="{lx}" y1="{ly}" x2="{}" y2="{ly}" stroke="{color}" stroke-width="2"{dash}/><text x="{}" y="{}">{}</text>"#,
        lx + 26.0,
        lx + LEGEND_TEXT,
        ly + 4.0,
        esc(&s.label)
    );
}

/// Renders SVG text to PNG bytes with the bundled font.
pub fn png(svg_text: &str) -> Result<Vec<u8>, String> {
    use resvg::{tiny_skia, usvg};
    let mut opt = usvg::Options::default();
    std::sync::Arc::make_mut(&mut opt.fontdb).load_font_data(FONT.to_vec());
    let tree = usvg::Tree::from_str(svg_text, &opt).map_err(|e| e.to_string())?;
    let size = tree.size().to_int_size();
    let mut pixmap = tiny_skia::Pixmap::new(size.width(), size.height()).ok_or("empty picture")?;
    resvg::render(&tree, tiny_skia::Transform::default(), &mut pixmap.as_mut());
    pixmap.encode_png().map_err(|e| e.to_string())
}

/// Writes `stem.svg` and `stem.png` into `dir`.
pub fn write(c: &Chart, dir: &Path, stem: &str) -> Result<(), OutputError> {
    let text = svg(c);
    write_atomic(&dir.join(format!("{stem}.svg")), text.as_bytes())?;
    let bytes = png(&text).map_err(|reason| OutputError::Write { path: dir.join(format!("{stem}.png")), reason })?;
    write_atomic(&dir.join(format!("{stem}.png")), &bytes)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn chart(label: &str) -> Chart {
        let series = vec![Series {
            label: label.into(),
            x: vec![0.0, 1.0],
            y: vec![0.0, 1.0],
            dashed: false,
            color: None,
            band: None,
        }];
        Chart { series, ..Default::default() }
    }

    fn width(svg: &str) -> f64 {
        let at = svg.find("width=\"").expect("a width") + 7;
        svg[at..].split('"').next().and_then(|w| w.parse().ok()).expect("a number")
    }

    #[test]
    fn the_picture_widens_for_a_long_legend_label_instead_of_cutting_it() {
        assert_eq!(width(&svg(&chart("sphere@rapier"))), W);
        let long = "medium=coke-a+large=coke-a@rapier";
        let w = width(&svg(&chart(long)));
        // The label needs up to 8 px a character from where it starts.
        assert!(w >= W - RIGHT + LEGEND_GAP + LEGEND_TEXT + 8.0 * long.len() as f64, "{w}");
    }
}
