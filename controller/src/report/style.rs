//! The look every figure of the project shares: the run's SVGs and
//! `report`'s (the plot module) and `cargo xtask scale`'s `scale.svg`
//! (xtask includes this file by path: it depends on `plotters` and `std`
//! only). A palette, readable fonts, axis ranges that are always finite and
//! never degenerate ([`axis_range`]), tick labels, one chart builder and
//! mesh, polylines clipped to a chart, and a legend drawn in its own area,
//! outside the data ([`draw_legend`]).

use std::ops::Range;

use plotters::coord::Shift;
use plotters::coord::cartesian::Cartesian2d;
use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;

/// A drawing error of any backend.
pub type DrawResult = Result<(), Box<dyn std::error::Error>>;

/// A chart with linear f64 axes (log axes plot log10 of the values).
pub type Chart<'a, DB> = ChartContext<'a, DB, Cartesian2d<RangedCoordf64, RangedCoordf64>>;

/// Font family of every text.
pub const FONT: &str = "sans-serif";
/// Font sizes in plotters' units (the SVG's font-size is 1/1.24 of
/// them: 17 is 13.7 px): figure title, panel caption, tick labels, axis
/// descriptions, legend.
pub const TITLE_PX: u32 = 26;
/// See [`TITLE_PX`].
pub const CAPTION_PX: u32 = 21;
/// See [`TITLE_PX`].
pub const TICK_PX: u32 = 17;
/// See [`TITLE_PX`].
pub const AXIS_PX: u32 = 18;
/// See [`TITLE_PX`].
pub const LEGEND_PX: u32 = 17;

/// Line colours (the tab10 palette: distinct on white, no yellow).
pub const COLORS: [RGBColor; 8] = [
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(44, 160, 44),
    RGBColor(214, 39, 40),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(127, 127, 127),
];

/// The colour of series `i`.
pub fn color(i: usize) -> RGBColor {
    COLORS[i % COLORS.len()]
}

/// Targets and references: black, dashed, drawn over the traces.
pub const TARGET_COLOR: RGBColor = RGBColor(0, 0, 0);
/// Dash and gap of a target line (px).
pub const TARGET_DASH: (u32, u32) = (9, 5);
/// Control bounds: dark grey, dotted.
pub const BOUND_COLOR: RGBColor = RGBColor(90, 90, 90);
/// Dash and gap of a bound line (px).
pub const BOUND_DASH: (u32, u32) = (3, 3);
/// Shaded bands (the comfort band).
pub const BAND_COLOR: RGBColor = RGBColor(120, 200, 120);

/// Magnitudes at or above this are "unbounded" (`DBL_MAX` is the
/// "no bound" of some exporters): never drawn, never on an axis.
pub const UNBOUNDED: f64 = 1e300;

/// `v` is finite and below [`UNBOUNDED`].
pub fn is_bounded(v: f64) -> bool {
    v.is_finite() && v.abs() < UNBOUNDED
}

/// The (lo, hi) of an axis over `values`, padded by `pad` of the span on
/// each side. Unbounded values ([`is_bounded`]) are left out; the result
/// is always finite, lo < hi, and its span is representable and at least
/// 1e-9 of its magnitude, so tick generation terminates. No value: (0, 1);
/// one value c: c +- 5% of |c| (+- 1 at 0).
pub fn axis_range(values: impl IntoIterator<Item = f64>, pad: f64) -> (f64, f64) {
    let Some((lo, hi)) = span(values) else {
        return (0.0, 1.0);
    };
    let mag = lo.abs().max(hi.abs());
    let min_span = 1e-9 * mag;
    if hi - lo <= min_span {
        let c = 0.5 * (lo + hi);
        let half = if c == 0.0 { 1.0 } else { 0.05 * c.abs() };
        return (c - half, c + half);
    }
    let p = pad.clamp(0.0, 1.0) * (hi - lo);
    (lo - p, hi + p)
}

/// The (min, max) of the bounded values, if any.
pub fn span(values: impl IntoIterator<Item = f64>) -> Option<(f64, f64)> {
    values
        .into_iter()
        .filter(|v| is_bounded(*v))
        .fold(None, |acc, v| match acc {
            None => Some((v, v)),
            Some((a, b)) => Some((a.min(v), b.max(v))),
        })
}

/// The label of log10-axis tick `v`: 10^v to one significant digit, as a
/// plain decimal between 1e-3 and 1e4 (0.03, 1, 200), else as 1e-5.
pub fn tick_10(v: f64) -> String {
    let x = 10f64.powf(v);
    if !(1e-3..1e4).contains(&x) {
        return format!("{x:.0e}");
    }
    let digits = (-x.log10().floor()).max(0.0) as usize;
    let p = 10f64.powi(x.log10().floor() as i32);
    format!("{:.*}", digits, (x / p).round() * p)
}

/// The label of linear-axis tick `v` with `digits` decimals, never `-0`.
pub fn tick_linear(v: f64, digits: usize) -> String {
    let s = format!("{v:.digits$}");
    if s.trim_start_matches('-')
        .chars()
        .all(|c| c == '0' || c == '.')
    {
        s.trim_start_matches('-').to_string()
    } else {
        s
    }
}

/// Decimals that tell `ticks` ticks over `range` apart.
pub fn tick_digits(range: &Range<f64>, ticks: usize) -> usize {
    let step = (range.end - range.start) / ticks.max(1) as f64;
    (-step.log10().floor()).clamp(0.0, 9.0) as usize
}

/// A chart on `area` with `caption` over it, x over `x` and y over `y`
/// (both made finite and non-degenerate by [`axis_range`] if they are not).
pub fn chart<'a, DB: DrawingBackend>(
    area: &'a DrawingArea<DB, Shift>,
    caption: &str,
    x: Range<f64>,
    y: Range<f64>,
) -> Result<Chart<'a, DB>, Box<dyn std::error::Error>>
where
    DB::ErrorType: 'static,
{
    let fix = |r: Range<f64>| {
        let (a, b) = axis_range([r.start, r.end], 0.0);
        a..b
    };
    let mut b = ChartBuilder::on(area);
    b.margin(8)
        .margin_right(16)
        .x_label_area_size(44)
        .y_label_area_size(78);
    if !caption.is_empty() {
        b.caption(caption, (FONT, CAPTION_PX));
    }
    Ok(b.build_cartesian_2d(fix(x), fix(y))?)
}

/// The grid, ticks and axis descriptions of `chart`: `log_y` labels the
/// y ticks as powers of ten (the chart plots log10 of the values).
pub fn mesh<DB: DrawingBackend>(
    chart: &mut Chart<'_, DB>,
    x_desc: &str,
    y_desc: &str,
    log_y: bool,
) -> DrawResult
where
    DB::ErrorType: 'static,
{
    let (x, y) = (chart.x_range(), chart.y_range());
    let (xd, yd) = (tick_digits(&x, 6), tick_digits(&y, 6));
    let x_fmt = move |v: &f64| tick_linear(*v, xd);
    let y_fmt = move |v: &f64| {
        if log_y {
            tick_10(*v)
        } else {
            tick_linear(*v, yd)
        }
    };
    chart
        .configure_mesh()
        .x_desc(x_desc)
        .y_desc(y_desc)
        .label_style((FONT, TICK_PX))
        .axis_desc_style((FONT, AXIS_PX))
        .x_labels(7)
        .y_labels(6)
        .x_label_formatter(&x_fmt)
        .y_label_formatter(&y_fmt)
        .light_line_style(BLACK.mix(0.04))
        .bold_line_style(BLACK.mix(0.12))
        .draw()?;
    Ok(())
}

/// `pts` cut to x in [x.start, x.end] (a segment that crosses an end is
/// cut there, by linear interpolation) with y clamped into `y`: what a
/// chart shows of a polyline, as plotters does not clip.
pub fn clip(pts: &[(f64, f64)], x: &Range<f64>, y: &Range<f64>) -> Vec<(f64, f64)> {
    let inside = |t: f64| t >= x.start && t <= x.end;
    let at = |a: (f64, f64), b: (f64, f64), t: f64| {
        let s = if b.0 == a.0 {
            0.0
        } else {
            (t - a.0) / (b.0 - a.0)
        };
        (t, a.1 + s * (b.1 - a.1))
    };
    let mut out = Vec::new();
    for (k, &p) in pts.iter().enumerate() {
        if k > 0 {
            let q = pts[k - 1];
            for edge in [x.start, x.end] {
                let crosses = (q.0 < edge && p.0 > edge) || (q.0 > edge && p.0 < edge);
                if crosses {
                    out.push(at(q, p, edge));
                }
            }
        }
        if inside(p.0) {
            out.push(p);
        }
    }
    let (lo, hi) = (y.start.min(y.end), y.start.max(y.end));
    out.into_iter()
        .map(|(t, v)| (t, if v.is_nan() { v } else { v.clamp(lo, hi) }))
        .collect()
}

/// What a legend entry shows beside its text.
#[derive(Debug, Clone, Copy)]
pub enum Swatch {
    /// A line of this colour and width; dashed with (dash, gap) px.
    Line(RGBColor, u32, Option<(u32, u32)>),
    /// A line over a light band of its colour (a mean +- std).
    LineBand(RGBColor),
    /// A line with a dot (measured points).
    LineDot(RGBColor),
    /// A filled box (a shaded band).
    Fill(RGBColor, f64),
}

/// One entry of a legend.
#[derive(Debug, Clone)]
pub struct LegendEntry {
    /// Its text.
    pub label: String,
    /// Its sample.
    pub swatch: Swatch,
}

impl LegendEntry {
    /// An entry `label` with `swatch`.
    pub fn new(label: impl Into<String>, swatch: Swatch) -> LegendEntry {
        LegendEntry {
            label: label.into(),
            swatch,
        }
    }
}

/// Height of one legend line (px).
const LEGEND_LINE: i32 = 24;
/// Width of a legend sample (px).
const SAMPLE_W: i32 = 30;

/// The width a legend column of `entries` needs (px), from an estimate of
/// the text width.
pub fn legend_width(entries: &[LegendEntry]) -> u32 {
    let chars = entries
        .iter()
        .map(|e| e.label.chars().count())
        .max()
        .unwrap_or(0);
    (SAMPLE_W as u32 + 18 + (chars as f64 * 0.5 * LEGEND_PX as f64) as u32).max(90)
}

/// `entries` in a column on `area` (its own area beside the data), from
/// `top` px down.
pub fn draw_legend<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    entries: &[LegendEntry],
    top: i32,
) -> DrawResult
where
    DB::ErrorType: 'static,
{
    let font = (FONT, LEGEND_PX).into_font();
    let (x0, x1) = (4, 4 + SAMPLE_W);
    for (k, e) in entries.iter().enumerate() {
        let y = top + k as i32 * LEGEND_LINE;
        let line =
            |c: RGBColor, w: u32| PathElement::new(vec![(x0, y), (x1, y)], c.stroke_width(w));
        match e.swatch {
            Swatch::Line(c, w, None) => area.draw(&line(c, w))?,
            Swatch::Line(c, w, Some((dash, gap))) => {
                let mut x = x0;
                while x < x1 {
                    let end = (x + dash as i32).min(x1);
                    area.draw(&PathElement::new(vec![(x, y), (end, y)], c.stroke_width(w)))?;
                    x += (dash + gap) as i32;
                }
            }
            Swatch::LineBand(c) => {
                area.draw(&Rectangle::new(
                    [(x0, y - 6), (x1, y + 6)],
                    c.mix(0.2).filled(),
                ))?;
                area.draw(&line(c, 2))?;
            }
            Swatch::LineDot(c) => {
                area.draw(&line(c, 2))?;
                area.draw(&Circle::new(((x0 + x1) / 2, y), 4, c.filled()))?;
            }
            Swatch::Fill(c, alpha) => {
                area.draw(&Rectangle::new(
                    [(x0, y - 6), (x1, y + 6)],
                    c.mix(alpha).filled(),
                ))?;
            }
        }
        area.draw(&Text::new(
            e.label.clone(),
            (x1 + 8, y - LEGEND_PX as i32 / 2),
            font.clone().color(&BLACK),
        ))?;
    }
    Ok(())
}

/// An SVG that says the drawing failed and why (a figure is never just
/// missing).
pub fn failed_svg(e: &dyn std::fmt::Display) -> String {
    format!(
        "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"800\" height=\"40\"><text x=\"10\" y=\"25\">plot failed: {}</text></svg>\n",
        e.to_string().replace('&', "&amp;").replace('<', "&lt;")
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn axis_ranges_are_finite_and_leave_unbounded_values_out() {
        let max = f64::MAX;
        // DBL_MAX bounds around ordinary data: the data's range.
        let (lo, hi) = axis_range([-max, 0.0, 10.0, max, f64::INFINITY, f64::NAN], 0.0);
        assert_eq!((lo, hi), (0.0, 10.0));
        // Only unbounded values: the default range.
        assert_eq!(axis_range([max, -max, 1e300], 0.05), (0.0, 1.0));
        // Just below the limit on both sides: finite, representable span.
        let (lo, hi) = axis_range([-9.9e299, 9.9e299], 0.06);
        assert!(lo.is_finite() && hi.is_finite() && (hi - lo).is_finite() && lo < hi);
        // A constant, or a span below the floating spacing: widened.
        assert_eq!(axis_range([0.0, 0.0], 0.06), (-1.0, 1.0));
        let (lo, hi) = axis_range([1e15, 1e15 + 0.125], 0.06);
        assert!(hi - lo >= 1e6, "{lo}..{hi}");
        let (lo, hi) = axis_range([-22.0], 0.0);
        assert!((lo + 23.1).abs() < 1e-12 && (hi + 20.9).abs() < 1e-12);
        // Padding.
        assert_eq!(axis_range([0.0, 10.0], 0.1), (-1.0, 11.0));
    }

    #[test]
    fn ticks_read_as_numbers() {
        let ticks: Vec<String> = [-5.0, -1.5, 0.0, 0.5, 2.3].map(tick_10).into();
        assert_eq!(ticks, ["1e-5", "0.03", "1", "3", "200"]);
        assert_eq!(tick_linear(-1e-17, 1), "0.0");
        assert_eq!(tick_linear(-0.25, 2), "-0.25");
        assert_eq!(tick_digits(&(0.0..20.0), 6), 0);
        assert_eq!(tick_digits(&(0.0..0.6), 6), 1);
    }

    #[test]
    fn polylines_are_cut_at_the_chart() {
        let pts = [(0.0, 0.0), (2.0, 4.0), (4.0, 1e306)];
        let got = clip(&pts, &(0.0..1.0), &(0.0..10.0));
        assert_eq!(got, [(0.0, 0.0), (1.0, 2.0)]);
        let got = clip(&pts, &(0.0..5.0), &(0.0..10.0));
        assert_eq!(got, [(0.0, 0.0), (2.0, 4.0), (4.0, 10.0)]);
    }
}
