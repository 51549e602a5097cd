//! Small, deterministic SVG figures: line/point plots with axes, rose (polar histogram)
//! plots, and projected pictures of a turf.
//!
//! Written here rather than with a plotting crate because reports must be byte-identical
//! from run to run and machine to machine: every coordinate is printed with a fixed number
//! of decimals, no fonts are measured or embedded (text is plain SVG `<text>`), and nothing
//! depends on time or locale.
//!
//! Uncertainty (ensemble intervals, see `crate::analysis::ensemble`) is drawn from one
//! field, [`Series::bounds`]: per point the absolute lower and upper y of its interval,
//! which [`Style::Band`] shades as a band around a centre line and [`Style::ErrorBars`]
//! draws as capped vertical bars. Absolute bounds rather than offsets from y, because
//! bootstrap intervals are asymmetric and come as (lo, hi). A plot that uses neither style
//! nor [`Plot::y_range`] renders to the same bytes as before these were added.

use std::fmt::Write;

/// How a series is drawn.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub enum Style {
    /// Polyline.
    #[default]
    Line,
    /// Dots.
    Points,
    /// Dashed polyline.
    Dashed,
    /// A shaded band between the lower and the upper [`Series::bounds`] (a polygon in the
    /// series colour at fill opacity 0.25, no stroke; needs at least two drawable points),
    /// drawn before, so under, every other series of the plot; and the centre polyline
    /// through `points`, drawn like [`Style::Line`].
    Band,
    /// Dots at `points`, each with a vertical bar from its lower to its upper
    /// [`Series::bounds`] and a short horizontal cap at both ends.
    ErrorBars,
    /// Open circles: values quoted from elsewhere (the paper's), drawn beside ours.
    Hollow,
    /// A shaded range between the lower and the upper [`Series::bounds`], as
    /// [`Style::Band`] but without a centre line (the y of `points` is not used): a range
    /// quoted from elsewhere, such as the paper's E = 20-65 MPa.
    Span,
}

/// One data series.
#[derive(Debug, Clone, Default)]
pub struct Series {
    /// Legend label.
    pub label: String,
    /// (x, y) points; non-finite points are skipped.
    pub points: Vec<(f64, f64)>,
    /// Drawing style.
    pub style: Style,
    /// Of [`Style::Band`] and [`Style::ErrorBars`] only (ignored otherwise): for point i,
    /// `bounds[i]` = (lower y, upper y) of its interval, absolute values. Such a series
    /// draws point i only if it has bounds and x, y and both bounds are finite.
    pub bounds: Vec<(f64, f64)>,
    /// Values quoted from elsewhere (the paper's), drawn beside ours: never judged
    /// outliers, so always inside the automatic axis ([`robust_range`] judges the others).
    pub quoted: bool,
}

/// A 2D plot.
#[derive(Debug, Clone, Default)]
pub struct Plot {
    /// Title.
    pub title: String,
    /// x axis label (with unit).
    pub xlabel: String,
    /// y axis label (with unit).
    pub ylabel: String,
    /// Series.
    pub series: Vec<Series>,
    /// Fixed y axis range (lower, upper), used exactly (no padding) when both are finite and
    /// lower < upper, and the series are then clipped to the plot's height; None (or an
    /// unusable range) = automatic: every drawn point and bound, padded by 5 %.
    pub y_range: Option<(f64, f64)>,
}

/// The points of a Band, ErrorBars or Span series that are drawn: (x, y, lower, upper), all
/// finite (y, unused by a Span, may be anything there).
fn bounded(s: &Series) -> Vec<(f64, f64, f64, f64)> {
    s.points
        .iter()
        .zip(&s.bounds)
        .map(|(&(x, y), &(lo, hi))| (x, y, lo, hi))
        .filter(|(x, y, lo, hi)| {
            x.is_finite()
                && (s.style == Style::Span || y.is_finite())
                && lo.is_finite()
                && hi.is_finite()
        })
        .collect()
}

/// The y values of a series that its drawing covers (and so the axis must show): the
/// points of a line or dots; the points and both bounds of a band or error bars; the
/// bounds of a span. With their x.
fn drawn_ys(s: &Series) -> Vec<(f64, f64)> {
    match s.style {
        Style::Line | Style::Points | Style::Dashed | Style::Hollow => s
            .points
            .iter()
            .copied()
            .filter(|(x, y)| x.is_finite() && y.is_finite())
            .collect(),
        Style::Band | Style::ErrorBars => bounded(s)
            .into_iter()
            .flat_map(|(x, y, lo, hi)| [(x, y), (x, lo), (x, hi)])
            .collect(),
        Style::Span => bounded(s)
            .into_iter()
            .flat_map(|(x, _, lo, hi)| [(x, lo), (x, hi)])
            .collect(),
    }
}

/// Tukey's "far out" fences: a y value beyond Q1 - 3 IQR or Q3 + 3 IQR of the values a
/// plot draws (those not [`Series::quoted`]) is an outlier, which does not stretch the
/// automatic axis.
const FENCE_IQR: f64 = 3.0;

/// Below this many y values no value is judged an outlier.
const MIN_VALUES_FOR_FENCES: usize = 8;

/// Quantile `p` of sorted values (linear between order statistics, R's type 7).
fn quantile(sorted: &[f64], p: f64) -> f64 {
    let h = (sorted.len() - 1) as f64 * p;
    let i = h.floor() as usize;
    let j = (i + 1).min(sorted.len() - 1);
    sorted[i] + (h - i as f64) * (sorted[j] - sorted[i])
}

/// The range of the finite values `ys` without their outliers (`FENCE_IQR`), when some
/// value is one: (smallest, largest) of the values inside the fences. None when no value
/// lies outside them, or when there are too few values (`MIN_VALUES_FOR_FENCES`) or no
/// spread (IQR = 0) to judge, so a plot without outliers keeps its axis (and its bytes).
pub fn robust_range(ys: &[f64]) -> Option<(f64, f64)> {
    let mut v: Vec<f64> = ys.iter().copied().filter(|y| y.is_finite()).collect();
    if v.len() < MIN_VALUES_FOR_FENCES {
        return None;
    }
    v.sort_by(f64::total_cmp);
    let (q1, q3) = (quantile(&v, 0.25), quantile(&v, 0.75));
    let iqr = q3 - q1;
    if iqr <= 0.0 {
        return None;
    }
    let (flo, fhi) = (q1 - FENCE_IQR * iqr, q3 + FENCE_IQR * iqr);
    let inside = || v.iter().copied().filter(|y| (flo..=fhi).contains(y));
    if inside().count() == v.len() {
        return None;
    }
    let lo = inside().fold(f64::INFINITY, f64::min);
    let hi = inside().fold(f64::NEG_INFINITY, f64::max);
    Some((lo, hi))
}

/// Half width of an error bar's cap, px.
const CAP_HALF_WIDTH: f64 = 4.0;

const COLORS: [&str; 8] = [
    "#1f77b4", "#d62728", "#2ca02c", "#ff7f0e", "#9467bd", "#8c564b", "#e377c2", "#17becf",
];

/// "Nice" tick positions covering [lo, hi].
fn ticks(lo: f64, hi: f64) -> Vec<f64> {
    let span = (hi - lo).max(1e-300);
    let raw = span / 5.0;
    let mag = crate::detmath::pow(10f64, crate::detmath::log10(raw).floor());
    let step = [1.0, 2.0, 5.0, 10.0]
        .iter()
        .map(|m| m * mag)
        .find(|s| span / s <= 6.0)
        .unwrap_or(10.0 * mag);
    let start = (lo / step).ceil() as i64;
    let end = (hi / step).floor() as i64;
    (start..=end).map(|k| k as f64 * step).collect()
}

fn fmt_tick(v: f64) -> String {
    if v == 0.0 {
        return "0".into();
    }
    let a = v.abs();
    if !(1e-3..1e5).contains(&a) {
        format!("{v:.1e}")
    } else if a >= 100.0 {
        format!("{v:.0}")
    } else {
        let s = format!("{v:.3}");
        s.trim_end_matches('0').trim_end_matches('.').to_string()
    }
}

fn esc(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
}

/// The frame of a plot: page size, margins, the plot area and the data ranges it maps.
struct Frame {
    w: f64,
    h: f64,
    ml: f64,
    mt: f64,
    pw: f64,
    ph: f64,
    x0: f64,
    x1: f64,
    y0: f64,
    y1: f64,
}

impl Frame {
    /// A page `w` x `h` px with margins (left, right, top, bottom) around the plot area,
    /// which maps data `x0..x1`, `y0..y1`.
    fn new(
        (w, h): (f64, f64),
        (ml, mr, mt, mb): (f64, f64, f64, f64),
        (x0, x1, y0, y1): (f64, f64, f64, f64),
    ) -> Self {
        Frame {
            w,
            h,
            ml,
            mt,
            pw: w - ml - mr,
            ph: h - mt - mb,
            x0,
            x1,
            y0,
            y1,
        }
    }

    /// The opening of the page: the `<svg>` element, its white background, and `title`
    /// centred over the plot area in `title_size` px.
    fn page(&self, o: &mut String, title: &str, title_size: u32) {
        let (w, h) = (self.w, self.h);
        let _ = writeln!(
            o,
            r#"<svg xmlns="http://www.w3.org/2000/svg" width="{w}" height="{h}" viewBox="0 0 {w} {h}" font-family="sans-serif" font-size="12">"#
        );
        let _ = writeln!(o, r#"<rect width="{w}" height="{h}" fill="white"/>"#);
        let _ = writeln!(
            o,
            r#"<text x="{:.1}" y="18" text-anchor="middle" font-size="{title_size}">{}</text>"#,
            self.ml + self.pw / 2.0,
            esc(title)
        );
    }

    /// Page x of data x.
    fn sx(&self, x: f64) -> f64 {
        self.ml + (x - self.x0) / (self.x1 - self.x0) * self.pw
    }

    /// Page y of data y.
    fn sy(&self, y: f64) -> f64 {
        self.mt + self.ph - (y - self.y0) / (self.y1 - self.y0) * self.ph
    }

    /// The axis labels: `xlabel` centred under the plot, `ylabel` turned upright at page
    /// x `ylabel_x`, centred beside it.
    fn axis_labels(&self, o: &mut String, xlabel: &str, ylabel: &str, ylabel_x: f64) {
        let _ = writeln!(
            o,
            r#"<text x="{:.1}" y="{:.1}" text-anchor="middle">{}</text>"#,
            self.ml + self.pw / 2.0,
            self.h - 10.0,
            esc(xlabel)
        );
        let _ = writeln!(
            o,
            r#"<text x="{ylabel_x}" y="{:.1}" text-anchor="middle" transform="rotate(-90 {ylabel_x} {:.1})">{}</text>"#,
            self.mt + self.ph / 2.0,
            self.mt + self.ph / 2.0,
            esc(ylabel)
        );
    }
}

impl Plot {
    /// Render to an SVG document (720 x 420 px, legend on the right).
    pub fn render(&self) -> String {
        let (x0, x1, y0, y1, clipped) = self.ranges();
        let fr = Frame::new((720.0, 420.0), (70.0, 230.0, 30.0, 50.0), (x0, x1, y0, y1));
        let (w, mt, ph) = (fr.w, fr.mt, fr.ph);
        let mut o = String::new();
        self.axes(&mut o, &fr);
        // With a fixed range, or outliers left out of the automatic one, data outside it
        // must not cover the title or the tick labels: series are clipped to the plot's
        // height (not its width, which is automatic and so only cuts the dots and caps at
        // the ends), and what lies beyond is marked at the edge.
        let clip = if clipped {
            let _ = writeln!(
                o,
                r#"<defs><clipPath id="plot-area"><rect x="0" y="{mt:.1}" width="{w}" height="{ph:.1}"/></clipPath></defs>"#
            );
            ("<g clip-path=\"url(#plot-area)\">\n", "</g>\n")
        } else {
            ("", "")
        };
        self.bands(&mut o, &fr, clip);
        self.lines_and_legend(&mut o, &fr, clip);
        if clipped {
            self.beyond(&mut o, &fr);
        }
        o.push_str("</svg>\n");
        o
    }

    /// The data ranges (x0, x1, y0, y1) and whether the series are clipped to the plot's
    /// height: y padded by 5 % unless [`Plot::y_range`] fixes it; automatic y covers every
    /// drawn value but the outliers ([`robust_range`]), which are then clipped and marked.
    fn ranges(&self) -> (f64, f64, f64, f64, bool) {
        let (mut x0, mut x1, mut y0, mut y1) = (
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::INFINITY,
            f64::NEG_INFINITY,
        );
        let mut ys = Vec::new();
        let (mut q0, mut q1) = (f64::INFINITY, f64::NEG_INFINITY);
        for s in &self.series {
            for (x, y) in drawn_ys(s) {
                x0 = x0.min(x);
                x1 = x1.max(x);
                y0 = y0.min(y);
                y1 = y1.max(y);
                if s.quoted {
                    (q0, q1) = (q0.min(y), q1.max(y));
                } else {
                    ys.push(y);
                }
            }
        }
        if !x0.is_finite() {
            (x0, x1, y0, y1) = (0.0, 1.0, 0.0, 1.0);
        }
        if x1 <= x0 {
            x1 = x0 + 1.0;
        }
        let fixed = self
            .y_range
            .filter(|(lo, hi)| lo.is_finite() && hi.is_finite() && lo < hi);
        if let Some((lo, hi)) = fixed {
            return (x0, x1, lo, hi, true);
        }
        let robust = robust_range(&ys);
        if let Some((lo, hi)) = robust {
            (y0, y1) = (lo.min(q0), hi.max(q1));
        }
        if y1 <= y0 {
            y1 = y0 + 1.0;
        }
        let pad = 0.05 * (y1 - y0);
        (x0, x1, y0 - pad, y1 + pad, robust.is_some())
    }

    /// The page, title, plot box, ticks and axis labels.
    fn axes(&self, o: &mut String, fr: &Frame) {
        let (ml, mt, pw, ph) = (fr.ml, fr.mt, fr.pw, fr.ph);
        fr.page(o, &self.title, 14);
        let _ = writeln!(
            o,
            r#"<rect x="{ml:.1}" y="{mt:.1}" width="{pw:.1}" height="{ph:.1}" fill="none" stroke="black"/>"#
        );
        for t in ticks(fr.x0, fr.x1) {
            let x = fr.sx(t);
            let _ = writeln!(
                o,
                r##"<line x1="{x:.2}" y1="{:.2}" x2="{x:.2}" y2="{:.2}" stroke="#ccc"/><text x="{x:.2}" y="{:.2}" text-anchor="middle">{}</text>"##,
                mt,
                mt + ph,
                mt + ph + 16.0,
                fmt_tick(t)
            );
        }
        for t in ticks(fr.y0, fr.y1) {
            let y = fr.sy(t);
            let _ = writeln!(
                o,
                r##"<line x1="{ml:.2}" y1="{y:.2}" x2="{:.2}" y2="{y:.2}" stroke="#ccc"/><text x="{:.2}" y="{:.2}" text-anchor="end">{}</text>"##,
                ml + pw,
                ml - 5.0,
                y + 4.0,
                fmt_tick(t)
            );
        }
        fr.axis_labels(o, &self.xlabel, &self.ylabel, 16.0);
    }

    /// Bands first, so that every line and dot is drawn on top of them.
    fn bands(&self, o: &mut String, fr: &Frame, (clip_open, clip_close): (&str, &str)) {
        for (k, s) in self.series.iter().enumerate() {
            if !matches!(s.style, Style::Band | Style::Span) {
                continue;
            }
            let c = COLORS[k % COLORS.len()];
            let b = bounded(s);
            if b.len() < 2 {
                continue;
            }
            let mut d = String::new();
            for &(x, _, _, hi) in &b {
                let _ = write!(d, "{:.2},{:.2} ", fr.sx(x), fr.sy(hi));
            }
            for &(x, _, lo, _) in b.iter().rev() {
                let _ = write!(d, "{:.2},{:.2} ", fr.sx(x), fr.sy(lo));
            }
            o.push_str(clip_open);
            let _ = writeln!(
                o,
                r#"<polygon points="{}" fill="{c}" fill-opacity="0.25" stroke="none"/>"#,
                d.trim_end()
            );
            o.push_str(clip_close);
        }
    }

    /// Every series' points, error bars or line, and its legend entry.
    fn lines_and_legend(&self, o: &mut String, fr: &Frame, (clip_open, clip_close): (&str, &str)) {
        let (ml, mt, pw) = (fr.ml, fr.mt, fr.pw);
        for (k, s) in self.series.iter().enumerate() {
            let c = COLORS[k % COLORS.len()];
            let good: Vec<(f64, f64)> = match s.style {
                Style::Band | Style::ErrorBars => {
                    bounded(s).iter().map(|&(x, y, _, _)| (x, y)).collect()
                }
                _ => s
                    .points
                    .iter()
                    .copied()
                    .filter(|(x, y)| x.is_finite() && y.is_finite())
                    .collect(),
            };
            o.push_str(clip_open);
            match s.style {
                Style::Span => {}
                Style::Hollow => {
                    for (x, y) in &good {
                        let _ = writeln!(
                            o,
                            r#"<circle cx="{:.2}" cy="{:.2}" r="4" fill="none" stroke="{c}" stroke-width="1.5"/>"#,
                            fr.sx(*x),
                            fr.sy(*y)
                        );
                    }
                }
                Style::Points => {
                    for (x, y) in &good {
                        let _ = writeln!(
                            o,
                            r#"<circle cx="{:.2}" cy="{:.2}" r="3" fill="{c}"/>"#,
                            fr.sx(*x),
                            fr.sy(*y)
                        );
                    }
                }
                Style::ErrorBars => {
                    for (x, y, lo, hi) in bounded(s) {
                        let (px, plo, phi) = (fr.sx(x), fr.sy(lo), fr.sy(hi));
                        let (l, r) = (px - CAP_HALF_WIDTH, px + CAP_HALF_WIDTH);
                        let _ = writeln!(
                            o,
                            r#"<line x1="{px:.2}" y1="{plo:.2}" x2="{px:.2}" y2="{phi:.2}" stroke="{c}"/><line x1="{l:.2}" y1="{plo:.2}" x2="{r:.2}" y2="{plo:.2}" stroke="{c}"/><line x1="{l:.2}" y1="{phi:.2}" x2="{r:.2}" y2="{phi:.2}" stroke="{c}"/>"#
                        );
                        let _ = writeln!(
                            o,
                            r#"<circle cx="{px:.2}" cy="{:.2}" r="3" fill="{c}"/>"#,
                            fr.sy(y)
                        );
                    }
                }
                Style::Line | Style::Dashed | Style::Band => {
                    let mut d = String::new();
                    for (x, y) in &good {
                        let _ = write!(d, "{:.2},{:.2} ", fr.sx(*x), fr.sy(*y));
                    }
                    let dash = if s.style == Style::Dashed {
                        r#" stroke-dasharray="6,4""#
                    } else {
                        ""
                    };
                    let _ = writeln!(
                        o,
                        r#"<polyline points="{}" fill="none" stroke="{c}" stroke-width="1.5"{dash}/>"#,
                        d.trim_end()
                    );
                }
            }
            o.push_str(clip_close);
            let ly = mt + 14.0 + 16.0 * k as f64;
            if matches!(s.style, Style::Band | Style::Span) {
                let _ = writeln!(
                    o,
                    r#"<rect x="{:.1}" y="{:.1}" width="12" height="10" fill="{c}" fill-opacity="0.25"/>"#,
                    ml + pw + 10.0,
                    ly - 7.5
                );
            }
            let _ = writeln!(
                o,
                r#"<rect x="{:.1}" y="{:.1}" width="12" height="3" fill="{c}"/><text x="{:.1}" y="{:.1}">{}</text>"#,
                ml + pw + 10.0,
                ly - 4.0,
                ml + pw + 26.0,
                ly,
                esc(&s.label)
            );
        }
    }

    /// What lies beyond the y axis (outliers, or values outside a fixed range): for each
    /// series and side, a triangle in its colour on the frame's edge at the x of its most
    /// extreme value; and below the legend, per side, how many values and the extreme.
    fn beyond(&self, o: &mut String, fr: &Frame) {
        let (ml, mt, pw, ph) = (fr.ml, fr.mt, fr.pw, fr.ph);
        // (count, extreme value) above and below, over all series.
        let mut sides = [(0usize, f64::NEG_INFINITY), (0usize, f64::INFINITY)];
        for (k, s) in self.series.iter().enumerate() {
            let c = COLORS[k % COLORS.len()];
            let ys = drawn_ys(s);
            let above = ys
                .iter()
                .filter(|(_, y)| *y > fr.y1)
                .max_by(|a, b| a.1.total_cmp(&b.1));
            let below = ys
                .iter()
                .filter(|(_, y)| *y < fr.y0)
                .min_by(|a, b| a.1.total_cmp(&b.1));
            for (side, extreme) in [(0, above), (1, below)] {
                let Some(&(x, y)) = extreme else {
                    continue;
                };
                let n = ys
                    .iter()
                    .filter(|(_, v)| if side == 0 { *v > fr.y1 } else { *v < fr.y0 })
                    .count();
                sides[side].0 += n;
                sides[side].1 = if side == 0 {
                    sides[side].1.max(y)
                } else {
                    sides[side].1.min(y)
                };
                let px = fr.sx(x).clamp(ml, ml + pw);
                let (tip, base) = if side == 0 {
                    (mt + 1.0, mt + 9.0)
                } else {
                    (mt + ph - 1.0, mt + ph - 9.0)
                };
                let _ = writeln!(
                    o,
                    r#"<path d="M {px:.2} {tip:.2} L {:.2} {base:.2} L {:.2} {base:.2} Z" fill="{c}"/>"#,
                    px - 5.0,
                    px + 5.0
                );
            }
        }
        let mut ly = mt + 14.0 + 16.0 * self.series.len() as f64 + 8.0;
        for (side, (n, extreme)) in sides.iter().enumerate() {
            if *n == 0 {
                continue;
            }
            let (mark, word) = if side == 0 {
                ("\u{25b2}", "above the axis, up to")
            } else {
                ("\u{25bc}", "below the axis, down to")
            };
            let _ = writeln!(
                o,
                r#"<text x="{:.1}" y="{ly:.1}">{mark} {n} {word} {}</text>"#,
                ml + pw + 10.0,
                fmt_tick(*extreme)
            );
            ly += 16.0;
        }
    }
}

/// A rose (polar histogram) of axial data over [0, 180) degrees, drawn symmetrically, with
/// a title; `counts` are the bins (equal width).
pub fn rose(title: &str, counts: &[u32]) -> String {
    let (w, h) = (320.0, 340.0);
    let (cx, cy, rmax) = (160.0, 180.0, 130.0);
    let max = counts.iter().copied().max().unwrap_or(1).max(1) as f64;
    let nb = counts.len().max(1);
    let mut o = String::new();
    let _ = writeln!(
        o,
        r#"<svg xmlns="http://www.w3.org/2000/svg" width="{w}" height="{h}" viewBox="0 0 {w} {h}" font-family="sans-serif" font-size="12">"#
    );
    let _ = writeln!(o, r#"<rect width="{w}" height="{h}" fill="white"/>"#);
    let _ = writeln!(
        o,
        r#"<text x="{cx}" y="20" text-anchor="middle" font-size="13">{}</text>"#,
        esc(title)
    );
    for f in [0.25, 0.5, 0.75, 1.0] {
        let _ = writeln!(
            o,
            r##"<circle cx="{cx}" cy="{cy}" r="{:.2}" fill="none" stroke="#ccc"/>"##,
            rmax * f
        );
    }
    for half in [0.0, std::f64::consts::PI] {
        for (k, &c) in counts.iter().enumerate() {
            let a0 = half + k as f64 * std::f64::consts::PI / nb as f64;
            let a1 = a0 + std::f64::consts::PI / nb as f64;
            let r = rmax * (c as f64 / max).sqrt();
            let p = |a: f64| {
                (
                    cx + r * crate::detmath::cos(a),
                    cy - r * crate::detmath::sin(a),
                )
            };
            let (x0, y0) = p(a0);
            let (x1, y1) = p(a1);
            let _ = writeln!(
                o,
                r##"<path d="M {cx} {cy} L {x0:.2} {y0:.2} A {r:.2} {r:.2} 0 0 0 {x1:.2} {y1:.2} Z" fill="#1f77b4" fill-opacity="0.7" stroke="#1f77b4"/>"##
            );
        }
    }
    let _ = writeln!(
        o,
        r#"<text x="{:.0}" y="{:.0}">x</text>"#,
        cx + rmax + 8.0,
        cy + 4.0
    );
    o.push_str("</svg>\n");
    o
}

/// Height in px of a side view ([`turf_picture`], [`turf_picture_coloured`]).
const SIDE_VIEW_H: f64 = 620.0;

/// The frame of a side view ([`turf_picture`], [`turf_picture_coloured`]), from its
/// points (horizontal, vertical) in um and the punch's height: 560 px hold 1.05 times the
/// highest of them, the plot is as wide as the points' horizontal extent and a 30 px
/// margin each side (200 to 1600 px).
struct SideView {
    /// Leftmost horizontal coordinate (um; 0 without points).
    x0: f64,
    /// px per um.
    scale: f64,
    /// Width of the plot (px).
    pw: f64,
}

impl SideView {
    fn new(points: impl Iterator<Item = (f64, f64)>, punch: Option<f64>) -> Self {
        let (mut x0, mut x1, mut z1) = (f64::INFINITY, f64::NEG_INFINITY, 0.0f64);
        for (x, z) in points {
            x0 = x0.min(x);
            x1 = x1.max(x);
            z1 = z1.max(z);
        }
        if let Some(p) = punch {
            z1 = z1.max(p);
        }
        if !x0.is_finite() {
            (x0, x1) = (0.0, 1.0);
        }
        let scale = 560.0 / (z1.max(1e-9) * 1.05);
        let pw = ((x1 - x0) * scale + 60.0).clamp(200.0, 1600.0);
        SideView { x0, scale, pw }
    }

    /// px of horizontal coordinate `x`.
    fn sx(&self, x: f64) -> f64 {
        30.0 + (x - self.x0) * self.scale
    }

    /// px of height `z`.
    fn sz(&self, z: f64) -> f64 {
        SIDE_VIEW_H - 30.0 - z * self.scale
    }

    /// The opening of the picture, `w` px wide: the `<svg>` element, its white background,
    /// `title` centred on top, and the ground line (z = 0) across the plot.
    fn head(&self, title: &str, w: f64) -> String {
        let (h, pw) = (SIDE_VIEW_H, self.pw);
        let mut o = String::new();
        let _ = writeln!(
            o,
            r#"<svg xmlns="http://www.w3.org/2000/svg" width="{w:.0}" height="{h}" viewBox="0 0 {w:.0} {h}" font-family="sans-serif" font-size="12">"#
        );
        let _ = writeln!(o, r#"<rect width="{w:.0}" height="{h}" fill="white"/>"#);
        let _ = writeln!(
            o,
            r#"<text x="{:.1}" y="16" text-anchor="middle">{}</text>"#,
            w / 2.0,
            esc(title)
        );
        let _ = writeln!(
            o,
            r##"<line x1="0" y1="{:.2}" x2="{pw:.0}" y2="{:.2}" stroke="#555" stroke-width="3"/>"##,
            self.sz(0.0),
            self.sz(0.0)
        );
        o
    }
}

/// A side view (x-z, or y-z) of tube centre lines: `lines` are polylines of (horizontal,
/// vertical) coordinates in um; `punch` draws the punch face at that height.
pub fn turf_picture(title: &str, lines: &[Vec<(f64, f64)>], punch: Option<f64>) -> String {
    let view = SideView::new(lines.iter().flatten().copied(), punch);
    let (w, h, scale) = (view.pw, SIDE_VIEW_H, view.scale);
    let mut o = view.head(title, w);
    if let Some(p) = punch {
        let _ = writeln!(
            o,
            r##"<line x1="0" y1="{:.2}" x2="{w:.0}" y2="{:.2}" stroke="#d62728" stroke-width="3"/>"##,
            view.sz(p),
            view.sz(p)
        );
    }
    for (k, l) in lines.iter().enumerate() {
        let c = COLORS[k % COLORS.len()];
        let mut d = String::new();
        for &(x, z) in l {
            let _ = write!(d, "{:.2},{:.2} ", view.sx(x), view.sz(z));
        }
        let _ = writeln!(
            o,
            r#"<polyline points="{}" fill="none" stroke="{c}" stroke-width="1"/>"#,
            d.trim_end()
        );
    }
    let _ = writeln!(
        o,
        r#"<text x="10" y="{:.0}">scale: {:.2} um per 100 px</text>"#,
        h - 8.0,
        100.0 / scale
    );
    o.push_str("</svg>\n");
    o
}

/// The colour of value `v` on the diverging scale of [`HeatMap`] and
/// [`turf_picture_coloured`]: white at 0, through salmon to dark red at `hi`, to blue at
/// `lo` (< 0); clamped beyond; light grey for NaN.
pub fn diverging_colour(v: f64, (lo, hi): (f64, f64)) -> String {
    if v.is_nan() {
        return "#dddddd".into();
    }
    let mix = |a: [f64; 3], b: [f64; 3], t: f64| -> [f64; 3] {
        [
            a[0] + (b[0] - a[0]) * t,
            a[1] + (b[1] - a[1]) * t,
            a[2] + (b[2] - a[2]) * t,
        ]
    };
    let white = [247.0, 247.0, 247.0];
    let c = if v >= 0.0 {
        let t = (v / hi.max(1e-300)).min(1.0);
        if t < 0.5 {
            mix(white, [244.0, 165.0, 130.0], 2.0 * t)
        } else {
            mix([244.0, 165.0, 130.0], [103.0, 0.0, 13.0], 2.0 * t - 1.0)
        }
    } else {
        let t = (v / lo.min(-1e-300)).min(1.0);
        mix(white, [33.0, 102.0, 172.0], t)
    };
    format!(
        "#{:02x}{:02x}{:02x}",
        c[0].round() as u8,
        c[1].round() as u8,
        c[2].round() as u8
    )
}

/// A vertical colour bar with ticks at `(x, top)`, `height` px high, for the scale `range`;
/// its label runs beside it (rotated) or, with `label_above`, horizontally above it.
fn colour_bar(
    o: &mut String,
    (x, top, height): (f64, f64, f64),
    range: (f64, f64),
    label: &str,
    label_above: bool,
) {
    let steps = 40;
    for k in 0..steps {
        let v = range.1 - (k as f64 + 0.5) / steps as f64 * (range.1 - range.0);
        let _ = writeln!(
            o,
            r#"<rect x="{x:.1}" y="{:.2}" width="16" height="{:.2}" fill="{}"/>"#,
            top + k as f64 * height / steps as f64,
            height / steps as f64 + 0.3,
            diverging_colour(v, range)
        );
    }
    for t in ticks(range.0, range.1) {
        let y = top + (range.1 - t) / (range.1 - range.0) * height;
        let _ = writeln!(
            o,
            r##"<line x1="{:.1}" y1="{y:.2}" x2="{:.1}" y2="{y:.2}" stroke="#000"/><text x="{:.1}" y="{:.2}">{}</text>"##,
            x + 16.0,
            x + 20.0,
            x + 23.0,
            y + 4.0,
            fmt_tick(t)
        );
    }
    if label_above {
        let _ = writeln!(
            o,
            r#"<text x="{x:.1}" y="{:.1}">{}</text>"#,
            top - 10.0,
            esc(label)
        );
    } else {
        let _ = writeln!(
            o,
            r#"<text x="{:.1}" y="{:.1}" text-anchor="middle" transform="rotate(-90 {:.1} {:.1})">{}</text>"#,
            x + 62.0,
            top + height / 2.0,
            x + 62.0,
            top + height / 2.0,
            esc(label)
        );
    }
}

/// A heat map: rectangular cells over `x_edges` x `y_edges`, cell (i, j) (x cell i, y cell
/// j) coloured by `values[i][j]` on [`diverging_colour`] over `range`, with a colour bar,
/// and `marks` (x, y) drawn as black rings.
#[derive(Debug, Clone, Default)]
pub struct HeatMap {
    /// Title.
    pub title: String,
    /// x axis label, with its unit.
    pub xlabel: String,
    /// y axis label, with its unit.
    pub ylabel: String,
    /// Colour bar label, with its unit.
    pub zlabel: String,
    /// Cell edges in x, ascending (one more than the x cells).
    pub x_edges: Vec<f64>,
    /// Cell edges in y, ascending (one more than the y cells).
    pub y_edges: Vec<f64>,
    /// `values[i][j]`: x cell i, y cell j (NaN: no value, grey).
    pub values: Vec<Vec<f64>>,
    /// (lowest, highest) value of the colour scale (lowest <= 0 < highest).
    pub range: (f64, f64),
    /// Points marked with a ring (data coordinates).
    pub marks: Vec<(f64, f64)>,
}

impl HeatMap {
    /// Render to an SVG document (720 x 420 px, colour bar on the right).
    pub fn render(&self) -> String {
        let first_last = |e: &[f64]| match (e.first(), e.last()) {
            (Some(a), Some(b)) if b > a => (*a, *b),
            _ => (0.0, 1.0),
        };
        let (x0, x1) = first_last(&self.x_edges);
        let (y0, y1) = first_last(&self.y_edges);
        let fr = Frame::new((720.0, 420.0), (70.0, 130.0, 30.0, 50.0), (x0, x1, y0, y1));
        let (ml, mt, pw, ph) = (fr.ml, fr.mt, fr.pw, fr.ph);
        let sx = |x: f64| fr.sx(x);
        let sy = |y: f64| fr.sy(y);
        let mut o = String::new();
        fr.page(&mut o, &self.title, 13);
        for (i, col) in self.values.iter().enumerate() {
            let (Some(&a), Some(&b)) = (self.x_edges.get(i), self.x_edges.get(i + 1)) else {
                continue;
            };
            for (j, v) in col.iter().enumerate() {
                let (Some(&c), Some(&d)) = (self.y_edges.get(j), self.y_edges.get(j + 1)) else {
                    continue;
                };
                let _ = writeln!(
                    o,
                    r#"<rect x="{:.2}" y="{:.2}" width="{:.2}" height="{:.2}" fill="{}"/>"#,
                    sx(a),
                    sy(d),
                    sx(b) - sx(a) + 0.3,
                    sy(c) - sy(d) + 0.3,
                    diverging_colour(*v, self.range)
                );
            }
        }
        for &(x, y) in &self.marks {
            let _ = writeln!(
                o,
                r##"<circle cx="{:.2}" cy="{:.2}" r="4" fill="none" stroke="#000" stroke-width="1.5"/>"##,
                sx(x),
                sy(y)
            );
        }
        let _ = writeln!(
            o,
            r##"<rect x="{ml}" y="{mt}" width="{pw}" height="{ph}" fill="none" stroke="#000"/>"##
        );
        for t in ticks(x0, x1) {
            let x = sx(t);
            let _ = writeln!(
                o,
                r##"<line x1="{x:.2}" y1="{:.1}" x2="{x:.2}" y2="{:.1}" stroke="#000"/><text x="{x:.2}" y="{:.1}" text-anchor="middle">{}</text>"##,
                mt + ph,
                mt + ph + 5.0,
                mt + ph + 18.0,
                fmt_tick(t)
            );
        }
        for t in ticks(y0, y1) {
            let y = sy(t);
            let _ = writeln!(
                o,
                r##"<line x1="{:.1}" y1="{y:.2}" x2="{ml}" y2="{y:.2}" stroke="#000"/><text x="{:.1}" y="{:.2}" text-anchor="end">{}</text>"##,
                ml - 5.0,
                ml - 8.0,
                y + 4.0,
                fmt_tick(t)
            );
        }
        fr.axis_labels(&mut o, &self.xlabel, &self.ylabel, 18.0);
        colour_bar(
            &mut o,
            (ml + pw + 20.0, mt, ph),
            self.range,
            &self.zlabel,
            false,
        );
        o.push_str("</svg>\n");
        o
    }
}

/// A side view of tube centre lines as [`turf_picture`], each point carrying a value
/// (horizontal, vertical, value) that colours the line on [`diverging_colour`] over
/// `range` (runs of one colour, the values quantised to 1/16 of the range, are one
/// polyline), with a colour bar labelled `zlabel` (above it, horizontally: keep it short).
pub fn turf_picture_coloured(
    title: &str,
    lines: &[Vec<(f64, f64, f64)>],
    punch: Option<f64>,
    range: (f64, f64),
    zlabel: &str,
) -> String {
    let view = SideView::new(lines.iter().flatten().map(|p| (p.0, p.1)), punch);
    let (pw, h, scale) = (view.pw, SIDE_VIEW_H, view.scale);
    let w = pw + 120.0;
    let mut o = view.head(title, w);
    if let Some(p) = punch {
        let _ = writeln!(
            o,
            r##"<line x1="0" y1="{:.2}" x2="{pw:.0}" y2="{:.2}" stroke="#555" stroke-width="3" stroke-dasharray="6 3"/>"##,
            view.sz(p),
            view.sz(p)
        );
    }
    let level = |v: f64| -> i64 {
        if v.is_nan() {
            i64::MIN
        } else {
            (v.clamp(range.0, range.1) / ((range.1 - range.0) / 16.0)).round() as i64
        }
    };
    // Segment i (point i to i + 1) has the value of point i; runs of segments of one
    // level are one polyline.
    for l in lines {
        let mut k = 0;
        while k + 1 < l.len() {
            let lv = level(l[k].2);
            let mut e = k + 1;
            while e + 1 < l.len() && level(l[e].2) == lv {
                e += 1;
            }
            // Segments k..e - 1: points k..=e.
            let mut d = String::new();
            for p in &l[k..=e] {
                let _ = write!(d, "{:.2},{:.2} ", view.sx(p.0), view.sz(p.1));
            }
            let v = if lv == i64::MIN {
                f64::NAN
            } else {
                lv as f64 * (range.1 - range.0) / 16.0
            };
            let _ = writeln!(
                o,
                r#"<polyline points="{}" fill="none" stroke="{}" stroke-width="1.5"/>"#,
                d.trim_end(),
                diverging_colour(v, range)
            );
            k = e;
        }
    }
    let _ = writeln!(
        o,
        r#"<text x="10" y="{:.0}">scale: {:.2} um per 100 px; dashed: punch face</text>"#,
        h - 8.0,
        100.0 / scale
    );
    colour_bar(&mut o, (pw + 10.0, 60.0, 400.0), range, zlabel, true);
    o.push_str("</svg>\n");
    o
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rendering_is_deterministic_and_well_formed() {
        let p = Plot {
            title: "stress <strain>".into(),
            xlabel: "strain".into(),
            ylabel: "stress (MPa)".into(),
            series: vec![Series {
                label: "a".into(),
                points: vec![(0.0, 0.0), (0.05, 1.2), (0.1, f64::NAN), (0.1, 0.8)],
                style: Style::Line,
                ..Default::default()
            }],
            ..Default::default()
        };
        let a = p.render();
        assert_eq!(a, p.render());
        assert!(a.starts_with("<svg") && a.trim_end().ends_with("</svg>"));
        assert!(a.contains("stress &lt;strain&gt;"));
        assert!(!a.contains("NaN"));
        let r = rose("t", &[1, 0, 3]);
        assert_eq!(r.matches("<path").count(), 6);
        let t = turf_picture("t", &[vec![(0.0, 0.0), (0.1, 1.0)]], Some(1.2));
        assert!(t.contains("polyline"));
    }

    /// A plot with every pre-existing feature (all three styles, a skipped non-finite point,
    /// escaped text, more series than one colour) and a degenerate one (a single point).
    fn legacy_plots() -> [Plot; 2] {
        let wave: Vec<(f64, f64)> = (0..25)
            .map(|i| {
                let x = i as f64 * 0.01;
                (x, crate::detmath::sin(7.0 * x) * 3.0 + 1.5)
            })
            .collect();
        let a = Plot {
            title: "legacy <all styles> & more".into(),
            xlabel: "strain".into(),
            ylabel: "stress (MPa)".into(),
            series: vec![
                Series {
                    label: "line".into(),
                    points: wave.clone(),
                    style: Style::Line,
                    ..Default::default()
                },
                Series {
                    label: "points".into(),
                    points: vec![(0.02, -1.0), (f64::NAN, 2.0), (0.2, 4.25)],
                    style: Style::Points,
                    ..Default::default()
                },
                Series {
                    label: "dashed".into(),
                    points: vec![(0.0, 0.5), (0.24, 3.0)],
                    style: Style::Dashed,
                    ..Default::default()
                },
            ],
            ..Default::default()
        };
        let b = Plot {
            title: "one point".into(),
            xlabel: "x".into(),
            ylabel: "y".into(),
            series: vec![Series {
                label: "p".into(),
                points: vec![(2.0, 2.0)],
                style: Style::Points,
                ..Default::default()
            }],
            ..Default::default()
        };
        [a, b]
    }

    #[test]
    fn legacy_plots_render_byte_identically_to_the_pre_band_renderer() {
        // Recorded from the renderer as it was before bands, error bars and y_range were
        // added (commit 4df4ff1): plots that use none of them must keep their exact bytes.
        let expected = [
            "eae76476367f229946c03f1c6613af3f7544e6827511c154e288bf726bac4e30",
            "e3e28537441d2e67af60bfaaafa9847a00e3482a6ea007d16dcbd98791f5fc26",
        ];
        for (p, want) in legacy_plots().iter().zip(expected) {
            let got = blake3::hash(p.render().as_bytes()).to_hex().to_string();
            assert_eq!(got, want, "{}", p.title);
        }
    }

    /// The numbers of every `attr="..."` of the elements named `tag`, in order.
    fn attr_values(svg: &str, tag: &str, attr: &str) -> Vec<f64> {
        let open = format!("<{tag} ");
        let key = format!(" {attr}=\"");
        svg.split(open.as_str())
            .skip(1)
            .filter_map(|el| {
                // A leading space, so that the first attribute matches the key too.
                let el = format!(" {}", &el[..el.find("/>").unwrap()]);
                let start = el.find(key.as_str())? + key.len();
                Some(el[start..start + el[start..].find('"').unwrap()].to_string())
            })
            .flat_map(|v| {
                v.split([' ', ','])
                    .map(|t| t.parse::<f64>().unwrap())
                    .collect::<Vec<_>>()
            })
            .collect()
    }

    /// Five points of y = x^2 on [0, 1] with the asymmetric interval [y - 0.1, y + 3],
    /// one of them with a NaN lower bound, as `style`; and a plain line drawn before it.
    fn interval_plot(style: Style) -> Plot {
        let xs = [0.0, 0.25, 0.5, 0.75, 1.0];
        let points: Vec<(f64, f64)> = xs.iter().map(|&x| (x, x * x)).collect();
        let mut bounds: Vec<(f64, f64)> = xs.iter().map(|&x| (x * x - 0.1, x * x + 3.0)).collect();
        bounds[2].0 = f64::NAN;
        Plot {
            title: "interval".into(),
            series: vec![
                Series {
                    label: "line".into(),
                    points: vec![(0.0, 0.2), (1.0, 0.4)],
                    ..Default::default()
                },
                Series {
                    label: "mean and 95 % interval".into(),
                    points,
                    style,
                    bounds,
                    quoted: false,
                },
            ],
            ..Default::default()
        }
    }

    /// Plot frame in px: (left, right, top, bottom) of the default layout.
    const FRAME: (f64, f64, f64, f64) = (70.0, 490.0, 30.0, 370.0);

    #[test]
    fn band_is_a_translucent_polygon_under_the_lines_inside_the_frame() {
        let svg = interval_plot(Style::Band).render();
        assert_eq!(svg.matches("<polygon").count(), 1);
        // Four drawable points (the NaN bound drops one): upper and lower curve, 8 vertices.
        let v = attr_values(&svg, "polygon", "points");
        assert_eq!(v.len(), 2 * 8, "{v:?}");
        let poly = &svg[svg.find("<polygon").unwrap()..];
        let poly = &poly[..poly.find("/>").unwrap()];
        assert!(poly.contains(r##"fill="#d62728" fill-opacity="0.25" stroke="none""##));
        // Drawn before the first series' line, although listed after it.
        assert!(svg.find("<polygon").unwrap() < svg.find("<polyline").unwrap());
        // The centre line through the 4 drawable points, after the plain line.
        let lines = attr_values(&svg, "polyline", "points");
        assert_eq!(lines.len(), 2 * (2 + 4));
        // The axis covers the bounds: the upper curve (y up to 4) stays inside the frame.
        let (l, r, t, b) = FRAME;
        for p in v.chunks(2) {
            assert!((l..=r).contains(&p[0]) && (t..=b).contains(&p[1]), "{p:?}");
        }
        assert!(v.iter().skip(1).step_by(2).any(|&y| y < t + 20.0));
        // A band of one drawable point has no area: no polygon.
        let mut one = interval_plot(Style::Band);
        one.series[1].bounds.truncate(1);
        assert_eq!(one.render().matches("<polygon").count(), 0);
    }

    #[test]
    fn error_bars_are_three_lines_and_a_dot_per_point_inside_the_frame() {
        let svg = interval_plot(Style::ErrorBars).render();
        // Grid lines are grey; the series' own lines are in its colour (#d62728).
        let own = svg.matches(r##"stroke="#d62728"/>"##).count();
        assert_eq!(own, 3 * 4);
        assert_eq!(svg.matches("<circle").count(), 4);
        let (l, r, t, b) = FRAME;
        let ys = attr_values(&svg, "line", "y1");
        assert!(ys.iter().all(|y| (t..=b).contains(y)), "{ys:?}");
        let xs = attr_values(&svg, "line", "x1");
        assert!(xs.iter().all(|x| (l - 4.0..=r).contains(x)), "{xs:?}");
        // Asymmetric: the bar of x = 1 (y = 1, bounds 0.9 and 4) is longer above the dot.
        let cy = *attr_values(&svg, "circle", "cy").last().unwrap();
        let bar: Vec<f64> = svg
            .lines()
            .rfind(|s| s.contains(r##"stroke="#d62728"/>"##))
            .map(|s| attr_values(s, "line", "y1"))
            .unwrap();
        let (lo_px, hi_px) = (bar[0], bar[2]);
        assert!(
            hi_px < cy && cy < lo_px && cy - hi_px > 10.0 * (lo_px - cy),
            "{bar:?} {cy}"
        );
        assert!(!svg.contains("<polygon") && !svg.contains("NaN"));
    }

    #[test]
    fn fixed_y_range_sets_the_ticks_and_clips_the_series() {
        let mut p = interval_plot(Style::ErrorBars);
        let auto = p.render();
        assert!(!auto.contains("clip-path"));
        p.y_range = Some((0.0, 1.0));
        let svg = p.render();
        // Tick labels 0, 0.2, ..., 1 only: the bounds (up to 4) no longer stretch the axis.
        let labels: Vec<String> = svg
            .lines()
            .filter(|s| s.contains(r#"text-anchor="end""#))
            .map(|s| s[s.rfind("\">").unwrap() + 2..s.rfind("</text>").unwrap()].to_string())
            .collect();
        assert_eq!(labels, ["0", "0.2", "0.4", "0.6", "0.8", "1"]);
        // The y = 1 point sits exactly on the top of the frame (no padding).
        let cy = *attr_values(&svg, "circle", "cy").last().unwrap();
        assert_eq!(cy, FRAME.2);
        assert_eq!(svg.matches("<clipPath").count(), 1);
        assert_eq!(
            svg.matches(r##"<g clip-path="url(#plot-area)">"##).count(),
            2
        );
        // Unusable ranges fall back to the automatic axis, bytes and all.
        for bad in [(1.0, 1.0), (2.0, 1.0), (f64::NAN, 1.0)] {
            p.y_range = Some(bad);
            assert_eq!(p.render(), auto);
        }
    }

    /// The y tick labels of a rendered plot.
    fn y_tick_labels(svg: &str) -> Vec<String> {
        svg.lines()
            .filter(|s| s.contains(r#"text-anchor="end""#))
            .map(|s| s[s.rfind("\">").unwrap() + 2..s.rfind("</text>").unwrap()].to_string())
            .collect()
    }

    #[test]
    fn one_outlier_does_not_set_the_axis_and_is_clipped_and_marked() {
        // 20 jobs' values between 1 and 2, and one at 1000 (a failed fit, say).
        let mut points: Vec<(f64, f64)> =
            (0..20).map(|i| (i as f64, 1.0 + 0.05 * i as f64)).collect();
        let plot = |points: Vec<(f64, f64)>| Plot {
            title: "t".into(),
            xlabel: "job (1)".into(),
            ylabel: "E (MPa)".into(),
            series: vec![Series {
                label: "jobs".into(),
                points,
                style: Style::Points,
                ..Default::default()
            }],
            ..Default::default()
        };
        let clean = plot(points.clone()).render();
        assert!(!clean.contains("clip-path") && !clean.contains("the axis"));
        points.push((7.5, 1000.0));
        points.push((8.5, 0.0)); // inside the fences (Q1 - 3 IQR = -0.18): kept on the axis
        let svg = plot(points).render();
        let labels = y_tick_labels(&svg);
        let top: f64 = labels.last().unwrap().parse().unwrap();
        let bottom: f64 = labels[0].parse().unwrap();
        assert!(top <= 2.0 && bottom <= 0.0, "{labels:?}");
        // Clipped to the plot area, and one triangle at the top edge at x = 7.5, in the
        // series colour, with the count and the value beside the legend.
        assert_eq!(
            svg.matches(r##"<g clip-path="url(#plot-area)">"##).count(),
            1
        );
        let marks: Vec<&str> = svg
            .lines()
            .filter(|l| l.starts_with("<path d=\"M"))
            .collect();
        assert_eq!(marks.len(), 1, "{marks:?}");
        assert!(marks[0].contains(r##"fill="#1f77b4""##));
        // `M x y L ...`: the tip's x and y.
        let tip: Vec<f64> = marks[0]
            .split(['"', ' '])
            .filter_map(|t| t.parse().ok())
            .collect();
        let (l, r, t, _) = FRAME;
        // x runs from 0 to 19: the outlier's x, 7.5, is 7.5 / 19 of the way across.
        assert!(
            (tip[0] - (l + 7.5 / 19.0 * (r - l))).abs() < 0.01,
            "{tip:?}"
        );
        assert_eq!(tip[1], t + 1.0, "{tip:?}");
        assert!(
            svg.contains("\u{25b2} 1 above the axis, up to 1000"),
            "{svg}"
        );
        assert!(!svg.contains("below the axis"));
    }

    #[test]
    fn outliers_are_judged_only_with_enough_values_and_spread() {
        assert_eq!(robust_range(&[1.0, 2.0, 3.0, 100.0]), None, "too few");
        assert_eq!(robust_range(&[1.0; 12]), None, "no spread");
        let mut v: Vec<f64> = (0..10).map(|i| i as f64).collect();
        assert_eq!(robust_range(&v), None, "no outlier");
        v.push(-100.0);
        v.push(f64::NAN);
        assert_eq!(robust_range(&v), Some((0.0, 9.0)));
    }

    #[test]
    fn reference_values_are_open_circles_and_ranges_shaded_without_a_line() {
        let p = Plot {
            title: "ours and the paper's".into(),
            xlabel: "rho_S (1/um^2)".into(),
            ylabel: "E (MPa)".into(),
            series: vec![
                Series {
                    label: "paper".into(),
                    points: vec![(50.0, 30.0), (100.0, 60.0)],
                    style: Style::Hollow,
                    quoted: true,
                    ..Default::default()
                },
                Series {
                    label: "paper range".into(),
                    points: vec![(90.0, f64::NAN), (110.0, f64::NAN)],
                    bounds: vec![(20.0, 65.0), (20.0, 65.0)],
                    style: Style::Span,
                    quoted: true,
                },
                // Ours: ten values near 1 and one far out.
                Series {
                    label: "ours".into(),
                    points: (0..10)
                        .map(|i| (50.0 + 5.0 * i as f64, 1.0 + 0.1 * i as f64))
                        .chain([(80.0, 1.0e4)])
                        .collect(),
                    style: Style::Points,
                    ..Default::default()
                },
            ],
            ..Default::default()
        };
        let svg = p.render();
        assert_eq!(svg.matches(r##"fill="none" stroke="#1f77b4""##).count(), 2);
        assert_eq!(svg.matches("<polygon").count(), 1);
        assert!(!svg.contains("<polyline"));
        // The quoted values set the axis with ours (20 to 65 and 1 to 1.9 are inside it),
        // never judged outliers themselves; our 1e4 is one (clipped and marked).
        let labels = y_tick_labels(&svg);
        let (lo, hi): (f64, f64) = (
            labels[0].parse().unwrap(),
            labels.last().unwrap().parse().unwrap(),
        );
        assert!(lo <= 1.0 && (60.0..1000.0).contains(&hi), "{labels:?}");
        assert!(svg.contains("1 above the axis, up to 10000"), "{svg}");
    }

    #[test]
    fn ticks_are_round_numbers_inside_the_range() {
        let t = ticks(0.0, 0.11);
        assert!(t.len() >= 3 && t.iter().all(|v| (0.0..=0.11).contains(v)));
        assert!((t[1] - t[0] - 0.02).abs() < 1e-12, "{t:?}");
    }

    #[test]
    fn heat_map_and_coloured_turf_are_deterministic_and_well_formed() {
        let hm = HeatMap {
            title: "local strain <per band>".into(),
            xlabel: "nominal strain (1)".into(),
            ylabel: "relaxed height (um)".into(),
            zlabel: "local strain (1)".into(),
            x_edges: vec![0.0, 0.01, 0.02],
            y_edges: vec![0.0, 1.0, 2.0, 3.0],
            values: vec![vec![0.0, 0.1, f64::NAN], vec![-0.05, 0.2, 0.5]],
            range: (-0.1, 0.4),
            marks: vec![(0.015, 2.5)],
        };
        let a = hm.render();
        assert_eq!(a, hm.render());
        assert!(a.starts_with("<svg") && a.trim_end().ends_with("</svg>"));
        assert!(a.contains("&lt;per band&gt;") && a.contains("<circle"));
        // Six cells, the NaN one grey; the 0.5 cell clamped to the darkest red.
        assert!(a.contains("#dddddd") && a.contains(&diverging_colour(0.4, hm.range)));
        assert_eq!(diverging_colour(0.0, (-1.0, 1.0)), "#f7f7f7");
        let lines = vec![vec![
            (0.0, 0.0, 0.0),
            (0.0, 1.0, 0.0),
            (0.1, 2.0, 0.3),
            (0.1, 3.0, 0.3),
        ]];
        let t = turf_picture_coloured("t", &lines, Some(2.0), (-0.1, 0.3), "local strain (1)");
        assert_eq!(
            t,
            turf_picture_coloured("t", &lines, Some(2.0), (-0.1, 0.3), "local strain (1)")
        );
        // Two runs of one colour: two polylines.
        assert_eq!(t.matches("<polyline").count(), 2);
    }
}
