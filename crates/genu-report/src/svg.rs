//! Small hand-written SVG plots: axes with ticks, labels and units, model
//! curves as paths and reference means as points with SD bars. No scripts,
//! so the report opens from the file system in any browser.

use std::fmt::Write;

/// One series in a plot.
#[derive(Debug, Clone)]
pub struct Series {
    pub label: String,
    pub color: String,
    pub kind: SeriesKind,
}

#[derive(Debug, Clone)]
pub enum SeriesKind {
    /// A polyline through (x, y) points (non-finite points are skipped).
    Line(Vec<(f64, f64)>),
    /// Points (x, y, sd) drawn with +-sd error bars.
    PointsSd(Vec<(f64, f64, f64)>),
}

/// A plot description; `id` becomes the SVG's `data-plot` attribute so tests
/// and readers can find it.
#[derive(Debug, Clone)]
pub struct Plot {
    pub id: String,
    pub title: String,
    pub x_label: String,
    pub y_label: String,
    pub series: Vec<Series>,
}

const W: f64 = 380.0;
const H: f64 = 260.0;
const LEFT: f64 = 58.0;
const RIGHT: f64 = 12.0;
const TOP: f64 = 28.0;
const BOTTOM: f64 = 44.0;

/// Escapes text for HTML/SVG content and attributes.
pub fn escape(s: &str) -> String {
    s.replace('&', "&amp;").replace('<', "&lt;").replace('>', "&gt;").replace('"', "&quot;")
}

/// Tick positions covering [lo, hi] with a 1-2-5 step, about `n` of them.
pub fn nice_ticks(lo: f64, hi: f64, n: usize) -> Vec<f64> {
    if !(lo.is_finite() && hi.is_finite()) || hi <= lo || n == 0 {
        return Vec::new();
    }
    let raw = (hi - lo) / n as f64;
    let mag = 10f64.powf(raw.log10().floor());
    let step = [1.0, 2.0, 5.0, 10.0].iter().map(|m| m * mag).find(|s| *s >= raw).unwrap_or(10.0 * mag);
    let start = (lo / step).ceil() as i64;
    let end = (hi / step).floor() as i64;
    (start..=end).map(|i| i as f64 * step).collect()
}

fn fmt_tick(v: f64) -> String {
    let s = format!("{:.4}", v);
    let s = s.trim_end_matches('0').trim_end_matches('.');
    if s == "-0" { "0".into() } else { s.to_string() }
}

/// Data extent over all series, padded so nothing sits on the frame.
fn extent(series: &[Series]) -> Option<(f64, f64, f64, f64)> {
    let mut xs = Vec::new();
    let mut ys = Vec::new();
    for s in series {
        match &s.kind {
            SeriesKind::Line(p) => p.iter().filter(|(x, y)| x.is_finite() && y.is_finite()).for_each(|(x, y)| {
                xs.push(*x);
                ys.push(*y)
            }),
            SeriesKind::PointsSd(p) => p.iter().filter(|(x, y, _)| x.is_finite() && y.is_finite()).for_each(|(x, y, sd)| {
                xs.push(*x);
                let sd = if sd.is_finite() { sd.abs() } else { 0.0 };
                ys.push(y - sd);
                ys.push(y + sd);
            }),
        }
    }
    let min = |v: &[f64]| v.iter().cloned().fold(f64::INFINITY, f64::min);
    let max = |v: &[f64]| v.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
    if xs.is_empty() {
        return None;
    }
    let (mut x0, mut x1, mut y0, mut y1) = (min(&xs), max(&xs), min(&ys), max(&ys));
    if x1 - x0 < 1e-12 {
        x0 -= 1.0;
        x1 += 1.0;
    }
    if y1 - y0 < 1e-12 {
        let d = if y0.abs() > 1e-9 { y0.abs() * 0.1 } else { 1.0 };
        y0 -= d;
        y1 += d;
    }
    let py = 0.05 * (y1 - y0);
    Some((x0, x1, y0 - py, y1 + py))
}

/// Renders the plot as an inline `<svg>` element. A plot without finite data
/// still renders its frame with a "no data" note so the gap is visible.
pub fn render(plot: &Plot) -> String {
    let mut o = String::new();
    let _ = write!(
        o,
        r#"<svg class="plot" data-plot="{}" xmlns="http://www.w3.org/2000/svg" width="{W}" height="{H}" viewBox="0 0 {W} {H}" role="img" aria-label="{}">"#,
        escape(&plot.id),
        escape(&plot.title)
    );
    let _ = write!(o, r#"<text x="{}" y="16" text-anchor="middle" class="title">{}</text>"#, W / 2.0, escape(&plot.title));
    let (pw, ph) = (W - LEFT - RIGHT, H - TOP - BOTTOM);
    let _ = write!(o, r##"<rect x="{LEFT}" y="{TOP}" width="{pw}" height="{ph}" fill="none" stroke="#888"/>"##);
    let _ = write!(o, r#"<text x="{}" y="{}" text-anchor="middle" class="axis">{}</text>"#, LEFT + pw / 2.0, H - 8.0, escape(&plot.x_label));
    let _ = write!(o, r#"<text transform="translate(14 {}) rotate(-90)" text-anchor="middle" class="axis">{}</text>"#, TOP + ph / 2.0, escape(&plot.y_label));
    let Some((x0, x1, y0, y1)) = extent(&plot.series) else {
        let _ = write!(o, r#"<text x="{}" y="{}" text-anchor="middle" class="axis">no data</text></svg>"#, LEFT + pw / 2.0, TOP + ph / 2.0);
        return o;
    };
    let sx = |x: f64| LEFT + (x - x0) / (x1 - x0) * pw;
    let sy = |y: f64| TOP + ph - (y - y0) / (y1 - y0) * ph;
    for t in nice_ticks(x0, x1, 6) {
        let x = sx(t);
        let _ = write!(o, r##"<line x1="{x:.1}" y1="{}" x2="{x:.1}" y2="{}" stroke="#888"/><line x1="{x:.1}" y1="{TOP}" x2="{x:.1}" y2="{}" stroke="#eee"/><text x="{x:.1}" y="{}" text-anchor="middle" class="tick">{}</text>"##, TOP + ph, TOP + ph + 4.0, TOP + ph, TOP + ph + 15.0, fmt_tick(t));
    }
    for t in nice_ticks(y0, y1, 5) {
        let y = sy(t);
        let _ = write!(o, r##"<line x1="{}" y1="{y:.1}" x2="{LEFT}" y2="{y:.1}" stroke="#888"/><line x1="{LEFT}" y1="{y:.1}" x2="{}" y2="{y:.1}" stroke="#eee"/><text x="{}" y="{:.1}" text-anchor="end" class="tick">{}</text>"##, LEFT - 4.0, LEFT + pw, LEFT - 6.0, y + 3.5, fmt_tick(t));
    }
    for s in &plot.series {
        let c = escape(&s.color);
        match &s.kind {
            SeriesKind::Line(p) => {
                let mut d = String::new();
                let mut pen_down = false;
                for (x, y) in p {
                    if x.is_finite() && y.is_finite() {
                        let _ = write!(d, "{}{:.2},{:.2} ", if pen_down { "L" } else { "M" }, sx(*x), sy(*y));
                        pen_down = true;
                    } else {
                        pen_down = false;
                    }
                }
                let _ = write!(o, r#"<path class="data" data-series="{}" d="{}" fill="none" stroke="{c}" stroke-width="1.4" stroke-opacity="0.85"/>"#, escape(&s.label), d.trim_end());
            }
            SeriesKind::PointsSd(p) => {
                let _ = write!(o, r#"<g class="ref" data-series="{}">"#, escape(&s.label));
                for (x, y, sd) in p.iter().filter(|(x, y, _)| x.is_finite() && y.is_finite()) {
                    let (cx, cy) = (sx(*x), sy(*y));
                    if sd.is_finite() && *sd > 0.0 {
                        let (a, b) = (sy(y - sd.abs()), sy(y + sd.abs()));
                        let _ = write!(o, r#"<line x1="{cx:.2}" y1="{a:.2}" x2="{cx:.2}" y2="{b:.2}" stroke="{c}"/><line x1="{:.2}" y1="{a:.2}" x2="{:.2}" y2="{a:.2}" stroke="{c}"/><line x1="{:.2}" y1="{b:.2}" x2="{:.2}" y2="{b:.2}" stroke="{c}"/>"#, cx - 4.0, cx + 4.0, cx - 4.0, cx + 4.0);
                    }
                    let _ = write!(o, r#"<circle cx="{cx:.2}" cy="{cy:.2}" r="3.5" fill="{c}"/>"#);
                }
                o.push_str("</g>");
            }
        }
    }
    o.push_str("</svg>");
    o
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ticks_cover_the_range_with_round_steps() {
        let t = nice_ticks(0.0, 93.0, 6);
        assert_eq!(t, vec![0.0, 20.0, 40.0, 60.0, 80.0]);
        let t = nice_ticks(-0.3, 0.7, 5);
        assert!(t.len() >= 4 && t[0] >= -0.3 && *t.last().unwrap() <= 0.7, "{t:?}");
    }

    #[test]
    fn a_line_series_becomes_a_path_with_every_finite_point() {
        let plot = Plot {
            id: "p".into(),
            title: "t <1>".into(),
            x_label: "x".into(),
            y_label: "y".into(),
            series: vec![Series { label: "a".into(), color: "#000".into(), kind: SeriesKind::Line(vec![(0.0, 1.0), (1.0, f64::NAN), (2.0, 3.0), (3.0, 4.0)]) }],
        };
        let s = render(&plot);
        assert!(s.contains("t &lt;1&gt;"));
        let d = s.split(r#"d=""#).nth(1).unwrap().split('"').next().unwrap();
        // The NaN breaks the line: M, then M L for the last two points.
        assert_eq!(d.matches('M').count(), 2, "{d}");
        assert_eq!(d.matches('L').count(), 1, "{d}");
    }
}
