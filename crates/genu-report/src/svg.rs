//! Small hand-written SVG plots: axes with ticks, labels and units, model
//! curves as paths, across-trial bands as filled polygons, reference means as
//! points with SD bars, and an optional logarithmic y axis for residuals. No
//! scripts, so the report opens from the file system in any browser.

use std::fmt::Write;

/// One series in a plot.
#[derive(Debug, Clone)]
pub struct Series {
    /// Legend text.
    pub label: String,
    /// CSS colour (e.g. `#1f77b4`).
    pub color: String,
    /// What is drawn and its data.
    pub kind: SeriesKind,
    /// How a line is stroked.
    pub style: LineStyle,
}

impl Series {
    /// A solid line of normal width.
    pub fn line(
        label: impl Into<String>,
        color: impl Into<String>,
        points: Vec<(f64, f64)>,
    ) -> Self {
        Series {
            label: label.into(),
            color: color.into(),
            kind: SeriesKind::Line(points),
            style: LineStyle::Normal,
        }
    }

    /// The series with another line style.
    pub fn with_style(mut self, style: LineStyle) -> Self {
        self.style = style;
        self
    }
}

/// How a line is stroked: the mean over trials stands out, single trials
/// stay in the background, limits (tolerances) are dashed.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LineStyle {
    /// Normal width, solid.
    Normal,
    /// Wide, solid: the mean over trials.
    Bold,
    /// Narrow, solid: single trials in the background.
    Thin,
    /// Dashed: limits and tolerances.
    Dashed,
}

/// What a series draws.
#[derive(Debug, Clone)]
pub enum SeriesKind {
    /// A polyline through (x, y) points (non-finite points break the line).
    Line(Vec<(f64, f64)>),
    /// Points (x, y, sd) drawn with +-sd error bars.
    PointsSd(Vec<(f64, f64, f64)>),
    /// Plain markers at (x, y).
    Points(Vec<(f64, f64)>),
    /// A filled band between lo and hi at each x: (x, lo, hi); a non-finite
    /// bound leaves a gap.
    Band(Vec<(f64, f64, f64)>),
}

/// A plot description; `id` becomes the SVG's `data-plot` attribute so tests
/// and readers can find it.
#[derive(Debug, Clone)]
pub struct Plot {
    /// Identifier, the SVG's `data-plot` attribute.
    pub id: String,
    /// Title shown above the plot.
    pub title: String,
    /// x-axis label with its unit.
    pub x_label: String,
    /// y-axis label with its unit.
    pub y_label: String,
    /// The series, drawn in order.
    pub series: Vec<Series>,
    /// Logarithmic y axis (values <= 0 are not drawn).
    pub log_y: bool,
}

impl Plot {
    /// A plot with a linear y axis.
    pub fn new(
        id: impl Into<String>,
        title: impl Into<String>,
        x_label: impl Into<String>,
        y_label: impl Into<String>,
        series: Vec<Series>,
    ) -> Self {
        Plot {
            id: id.into(),
            title: title.into(),
            x_label: x_label.into(),
            y_label: y_label.into(),
            series,
            log_y: false,
        }
    }
}

const W: f64 = 380.0;
const H: f64 = 260.0;
const LEFT: f64 = 58.0;
const RIGHT: f64 = 12.0;
const TOP: f64 = 28.0;
const BOTTOM: f64 = 44.0;

/// Escapes text for HTML/SVG content and attributes.
pub fn escape(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

/// Tick positions covering [lo, hi] with a 1-2-5 step, about `n` of them.
pub fn nice_ticks(lo: f64, hi: f64, n: usize) -> Vec<f64> {
    if !(lo.is_finite() && hi.is_finite()) || hi <= lo || n == 0 {
        return Vec::new();
    }
    let raw = (hi - lo) / n as f64;
    let mag = 10f64.powf(raw.log10().floor());
    let step = [1.0, 2.0, 5.0, 10.0]
        .iter()
        .map(|m| m * mag)
        .find(|s| *s >= raw)
        .unwrap_or(10.0 * mag);
    let start = (lo / step).ceil() as i64;
    let end = (hi / step).floor() as i64;
    (start..=end).map(|i| i as f64 * step).collect()
}

fn fmt_tick(v: f64) -> String {
    let s = format!("{:.4}", v);
    let s = s.trim_end_matches('0').trim_end_matches('.');
    if s == "-0" {
        "0".into()
    } else {
        s.to_string()
    }
}

/// A tick label for 10^e on a log axis: decades plainly between 0.001 and
/// 10000, as 1eN outside; other ticks with three significant digits.
fn fmt_log_tick(e: f64) -> String {
    let r = e.round();
    if (e - r).abs() < 1e-9 {
        if (-3.0..=4.0).contains(&r) {
            fmt_tick(10f64.powf(r))
        } else {
            format!("1e{}", r as i64)
        }
    } else {
        let v = 10f64.powf(e);
        let decimals = (2.0 - v.log10().floor()).max(0.0) as usize;
        format!("{v:.decimals$}")
    }
}

/// The series with y mapped to log10 (non-positive values become NaN).
fn log_series(series: &[Series]) -> Vec<Series> {
    let l = |y: f64| if y > 0.0 { y.log10() } else { f64::NAN };
    series
        .iter()
        .map(|s| {
            let kind = match &s.kind {
                SeriesKind::Line(p) => {
                    SeriesKind::Line(p.iter().map(|(x, y)| (*x, l(*y))).collect())
                }
                SeriesKind::Points(p) => {
                    SeriesKind::Points(p.iter().map(|(x, y)| (*x, l(*y))).collect())
                }
                SeriesKind::Band(p) => {
                    SeriesKind::Band(p.iter().map(|(x, a, b)| (*x, l(*a), l(*b))).collect())
                }
                // SD bars are symmetric in linear space only: drawn as their bounds.
                SeriesKind::PointsSd(p) => {
                    SeriesKind::PointsSd(p.iter().map(|(x, y, _)| (*x, l(*y), 0.0)).collect())
                }
            };
            Series { kind, ..s.clone() }
        })
        .collect()
}

/// Data extent over all series, padded so nothing sits on the frame.
fn extent(series: &[Series]) -> Option<(f64, f64, f64, f64)> {
    let mut xs = Vec::new();
    let mut ys = Vec::new();
    let mut push = |x: f64, y: f64| {
        if x.is_finite() && y.is_finite() {
            xs.push(x);
            ys.push(y);
        }
    };
    for s in series {
        match &s.kind {
            SeriesKind::Line(p) | SeriesKind::Points(p) => p.iter().for_each(|(x, y)| push(*x, *y)),
            SeriesKind::PointsSd(p) => p.iter().for_each(|(x, y, sd)| {
                let sd = if sd.is_finite() { sd.abs() } else { 0.0 };
                push(*x, y - sd);
                push(*x, y + sd);
            }),
            SeriesKind::Band(p) => p.iter().for_each(|(x, a, b)| {
                push(*x, *a);
                push(*x, *b);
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
    let (px, py) = (0.02 * (x1 - x0), 0.05 * (y1 - y0));
    Some((x0 - px, x1 + px, y0 - py, y1 + py))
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
    let _ = write!(
        o,
        r#"<text x="{}" y="16" text-anchor="middle" class="title">{}</text>"#,
        W / 2.0,
        escape(&plot.title)
    );
    let (pw, ph) = (W - LEFT - RIGHT, H - TOP - BOTTOM);
    let _ = write!(
        o,
        r##"<rect x="{LEFT}" y="{TOP}" width="{pw}" height="{ph}" fill="none" stroke="#888"/>"##
    );
    let _ = write!(
        o,
        r#"<text x="{}" y="{}" text-anchor="middle" class="axis">{}</text>"#,
        LEFT + pw / 2.0,
        H - 8.0,
        escape(&plot.x_label)
    );
    let y_label = if plot.log_y {
        format!("{} [log]", plot.y_label)
    } else {
        plot.y_label.clone()
    };
    let _ = write!(
        o,
        r#"<text transform="translate(14 {}) rotate(-90)" text-anchor="middle" class="axis">{}</text>"#,
        TOP + ph / 2.0,
        escape(&y_label)
    );
    let series = if plot.log_y {
        log_series(&plot.series)
    } else {
        plot.series.clone()
    };
    let Some((x0, x1, y0, y1)) = extent(&series) else {
        let _ = write!(
            o,
            r#"<text x="{}" y="{}" text-anchor="middle" class="axis">no data</text></svg>"#,
            LEFT + pw / 2.0,
            TOP + ph / 2.0
        );
        return o;
    };
    let sx = |x: f64| LEFT + (x - x0) / (x1 - x0) * pw;
    let sy = |y: f64| TOP + ph - (y - y0) / (y1 - y0) * ph;
    for t in nice_ticks(x0, x1, 6) {
        let x = sx(t);
        let _ = write!(
            o,
            r##"<line x1="{x:.1}" y1="{}" x2="{x:.1}" y2="{}" stroke="#888"/><line x1="{x:.1}" y1="{TOP}" x2="{x:.1}" y2="{}" stroke="#eee"/><text x="{x:.1}" y="{}" text-anchor="middle" class="tick">{}</text>"##,
            TOP + ph,
            TOP + ph + 4.0,
            TOP + ph,
            TOP + ph + 15.0,
            fmt_tick(t)
        );
    }
    let y_ticks = if plot.log_y {
        // Whole decades when the range spans at least two of them.
        let decades: Vec<f64> = ((y0.ceil() as i64)..=(y1.floor() as i64))
            .map(|e| e as f64)
            .collect();
        if decades.len() >= 2 {
            decades
        } else {
            nice_ticks(y0, y1, 4)
        }
    } else {
        nice_ticks(y0, y1, 5)
    };
    for t in y_ticks {
        let y = sy(t);
        let label = if plot.log_y {
            fmt_log_tick(t)
        } else {
            fmt_tick(t)
        };
        let _ = write!(
            o,
            r##"<line x1="{}" y1="{y:.1}" x2="{LEFT}" y2="{y:.1}" stroke="#888"/><line x1="{LEFT}" y1="{y:.1}" x2="{}" y2="{y:.1}" stroke="#eee"/><text x="{}" y="{:.1}" text-anchor="end" class="tick">{label}</text>"##,
            LEFT - 4.0,
            LEFT + pw,
            LEFT - 6.0,
            y + 3.5
        );
    }
    // Bands first so that lines and points are drawn over them.
    let mut ordered: Vec<&Series> = series
        .iter()
        .filter(|s| matches!(s.kind, SeriesKind::Band(_)))
        .collect();
    ordered.extend(
        series
            .iter()
            .filter(|s| !matches!(s.kind, SeriesKind::Band(_))),
    );
    for s in ordered {
        let c = escape(&s.color);
        let label = escape(&s.label);
        match &s.kind {
            SeriesKind::Line(p) => {
                let mut d = String::new();
                let mut pen_down = false;
                for (x, y) in p {
                    if x.is_finite() && y.is_finite() {
                        let _ = write!(
                            d,
                            "{}{:.2},{:.2} ",
                            if pen_down { "L" } else { "M" },
                            sx(*x),
                            sy(*y)
                        );
                        pen_down = true;
                    } else {
                        pen_down = false;
                    }
                }
                let (class, stroke) = match s.style {
                    LineStyle::Normal => ("data", r#"stroke-width="1.4" stroke-opacity="0.85""#),
                    LineStyle::Bold => ("data mean", r#"stroke-width="2.2""#),
                    LineStyle::Thin => ("data thin", r#"stroke-width="0.7" stroke-opacity="0.6""#),
                    LineStyle::Dashed => {
                        ("data limit", r#"stroke-width="1.2" stroke-dasharray="5 3""#)
                    }
                };
                if !d.is_empty() {
                    let _ = write!(
                        o,
                        r#"<path class="{class}" data-series="{label}" d="{}" fill="none" stroke="{c}" {stroke}/>"#,
                        d.trim_end()
                    );
                }
            }
            SeriesKind::Band(p) => {
                // One closed polygon per run of finite bins.
                let mut d = String::new();
                let finite =
                    |(x, a, b): &&(f64, f64, f64)| x.is_finite() && a.is_finite() && b.is_finite();
                let mut run: Vec<&(f64, f64, f64)> = Vec::new();
                let flush = |run: &mut Vec<&(f64, f64, f64)>, d: &mut String| {
                    if run.len() >= 2 {
                        for (k, (x, _, b)) in run.iter().enumerate() {
                            let _ = write!(
                                d,
                                "{}{:.2},{:.2} ",
                                if k == 0 { "M" } else { "L" },
                                sx(*x),
                                sy(*b)
                            );
                        }
                        for (x, a, _) in run.iter().rev() {
                            let _ = write!(d, "L{:.2},{:.2} ", sx(*x), sy(*a));
                        }
                        d.push_str("Z ");
                    }
                    run.clear();
                };
                for q in p {
                    if finite(&q) {
                        run.push(q);
                    } else {
                        flush(&mut run, &mut d);
                    }
                }
                flush(&mut run, &mut d);
                if !d.is_empty() {
                    let _ = write!(
                        o,
                        r#"<path class="band" data-series="{label}" d="{}" fill="{c}" fill-opacity="0.2" stroke="none"/>"#,
                        d.trim_end()
                    );
                }
            }
            SeriesKind::PointsSd(p) => {
                let _ = write!(o, r#"<g class="ref" data-series="{label}">"#);
                for (x, y, sd) in p.iter().filter(|(x, y, _)| x.is_finite() && y.is_finite()) {
                    let (cx, cy) = (sx(*x), sy(*y));
                    if sd.is_finite() && *sd > 0.0 {
                        let (a, b) = (sy(y - sd.abs()), sy(y + sd.abs()));
                        let _ = write!(
                            o,
                            r#"<line x1="{cx:.2}" y1="{a:.2}" x2="{cx:.2}" y2="{b:.2}" stroke="{c}"/><line x1="{:.2}" y1="{a:.2}" x2="{:.2}" y2="{a:.2}" stroke="{c}"/><line x1="{:.2}" y1="{b:.2}" x2="{:.2}" y2="{b:.2}" stroke="{c}"/>"#,
                            cx - 4.0,
                            cx + 4.0,
                            cx - 4.0,
                            cx + 4.0
                        );
                    }
                    let _ = write!(
                        o,
                        r#"<circle cx="{cx:.2}" cy="{cy:.2}" r="3.5" fill="{c}"/>"#
                    );
                }
                o.push_str("</g>");
            }
            SeriesKind::Points(p) => {
                let _ = write!(o, r#"<g class="points" data-series="{label}">"#);
                for (x, y) in p.iter().filter(|(x, y)| x.is_finite() && y.is_finite()) {
                    let _ = write!(
                        o,
                        r#"<circle cx="{:.2}" cy="{:.2}" r="2.5" fill="{c}"/>"#,
                        sx(*x),
                        sy(*y)
                    );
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
        assert!(
            t.len() >= 4 && t[0] >= -0.3 && *t.last().unwrap() <= 0.7,
            "{t:?}"
        );
    }

    #[test]
    fn a_line_series_becomes_a_path_with_every_finite_point() {
        let plot = Plot::new(
            "p",
            "t <1>",
            "x",
            "y",
            vec![Series::line(
                "a",
                "#000",
                vec![(0.0, 1.0), (1.0, f64::NAN), (2.0, 3.0), (3.0, 4.0)],
            )],
        );
        let s = render(&plot);
        assert!(s.contains("t &lt;1&gt;"));
        let d = s.split(r#"d=""#).nth(1).unwrap().split('"').next().unwrap();
        // The NaN breaks the line: M, then M L for the last two points.
        assert_eq!(d.matches('M').count(), 2, "{d}");
        assert_eq!(d.matches('L').count(), 1, "{d}");
    }

    #[test]
    fn a_band_with_a_gap_becomes_two_closed_polygons() {
        let band = vec![
            (0.0, 0.0, 1.0),
            (1.0, 0.5, 1.5),
            (2.0, f64::NAN, f64::NAN),
            (3.0, 1.0, 2.0),
            (4.0, 1.0, 3.0),
            (5.0, 2.0, 3.0),
        ];
        let plot = Plot::new(
            "b",
            "b",
            "x",
            "y",
            vec![Series {
                label: "sd".into(),
                color: "#00f".into(),
                kind: SeriesKind::Band(band),
                style: LineStyle::Normal,
            }],
        );
        let s = render(&plot);
        let d = s
            .split(r#"class="band""#)
            .nth(1)
            .unwrap()
            .split(r#" d=""#)
            .nth(1)
            .unwrap()
            .split('"')
            .next()
            .unwrap();
        assert_eq!(d.matches('Z').count(), 2, "{d}");
        // 2 + 3 points, each run drawn along the top and back along the bottom.
        assert_eq!(
            d.matches('M').count() + d.matches('L').count(),
            2 * 2 + 2 * 3,
            "{d}"
        );
    }

    #[test]
    fn a_log_axis_skips_non_positive_values_and_labels_decades() {
        let plot = Plot {
            log_y: true,
            ..Plot::new(
                "l",
                "l",
                "x",
                "y (N)",
                vec![Series::line(
                    "r",
                    "#000",
                    vec![(0.0, 1e-3), (1.0, 0.0), (2.0, 1e-1), (3.0, 10.0)],
                )],
            )
        };
        let s = render(&plot);
        let d = s.split(r#"d=""#).nth(1).unwrap().split('"').next().unwrap();
        assert_eq!(d.matches('M').count(), 2, "{d}");
        assert_eq!(d.matches('L').count(), 1, "{d}");
        for label in [">0.001<", ">0.01<", ">0.1<", ">1<", ">10<"] {
            assert!(s.contains(label), "missing tick {label}");
        }
        assert!(s.contains("y (N) [log]"));
    }
}
