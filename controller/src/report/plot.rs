//! SVG figures in the paper's style, for the main run and for the
//! `report` subcommand alike: a grid of panels over time, each curve the
//! mean over seeds with a +-1 std band, dashed reference lines (targets,
//! control bounds), a shaded comfort band, and a legend beside each panel.
//!
//! A caller describes a [`Figure`] (its [`Panel`]s of [`Curve`]s, each
//! curve one series per seed) and [`render`]s it; [`run_figures`] is the
//! main run's set. Variables are grouped into panels by unit
//! ([`unit_groups`]), so one panel never mixes metres with radians, and
//! the tracked states (with a cost weight) come first, apart from the
//! others.

use plotters::prelude::*;

use super::{RunMeta, SeedRun};

/// One variable: one series per seed, sample k at time k dt.
#[derive(Debug, Clone)]
pub struct Curve {
    /// Legend text.
    pub label: String,
    /// One series per seed (NaN and missing samples are skipped).
    pub series: Vec<Vec<f64>>,
}

/// What a dashed reference line marks.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RefKind {
    /// A target x*.
    Target,
    /// A control bound u_min or u_max.
    Bound,
}

/// A dashed horizontal line.
#[derive(Debug, Clone, PartialEq)]
pub struct RefLine {
    /// Its height.
    pub value: f64,
    /// What it marks.
    pub kind: RefKind,
    /// The curve it belongs to (drawn in its colour); None: all of them.
    pub curve: Option<usize>,
}

/// One panel: curves over time with their references.
#[derive(Debug, Clone, Default)]
pub struct Panel {
    /// Caption above the panel.
    pub title: String,
    /// Y axis label, with the unit.
    pub y_label: String,
    /// The curves.
    pub curves: Vec<Curve>,
    /// Dashed lines.
    pub refs: Vec<RefLine>,
    /// A shaded band (low, high), e.g. the comfort band.
    pub band: Option<(f64, f64)>,
    /// Piecewise constant samples: sample k holds over [t_k, t_k+1)
    /// (controls).
    pub hold: bool,
    /// Draw the legend beside the panel.
    pub legend: bool,
    /// Log-scale y axis (costs spanning decades); non-positive samples
    /// are skipped and the band is the geometric mean times/over its
    /// spread.
    pub log_y: bool,
}

impl Panel {
    /// A panel of states in `unit`: their targets dashed (None: the state
    /// has no cost weight), `band` shaded.
    pub fn states(
        title: String,
        unit: &str,
        curves: Vec<Curve>,
        targets: &[Option<f64>],
        band: Option<(f64, f64)>,
    ) -> Panel {
        Panel {
            title,
            y_label: with_unit("state", unit),
            curves,
            refs: refs_for(targets, RefKind::Target),
            band,
            legend: true,
            ..Panel::default()
        }
    }

    /// A panel of controls in `unit`, held over each step, their bounds
    /// `u_min[j]`, `u_max[j]` dotted.
    pub fn controls(
        title: String,
        unit: &str,
        curves: Vec<Curve>,
        u_min: &[f64],
        u_max: &[f64],
    ) -> Panel {
        let some = |v: &[f64]| v.iter().map(|b| Some(*b)).collect::<Vec<_>>();
        let mut refs = refs_for(&some(u_min), RefKind::Bound);
        refs.extend(refs_for(&some(u_max), RefKind::Bound));
        Panel {
            title,
            y_label: with_unit("control", unit),
            curves,
            refs,
            hold: true,
            legend: true,
            ..Panel::default()
        }
    }
}

/// `names[i]` for i in `idx`, comma separated.
pub fn names<S: AsRef<str>>(names: &[S], idx: &[usize]) -> String {
    idx.iter()
        .map(|&i| names[i].as_ref())
        .collect::<Vec<_>>()
        .join(", ")
}

/// A grid of panels sharing the time axis.
#[derive(Debug, Clone)]
pub struct Figure {
    /// Title above the grid.
    pub title: String,
    /// Sample spacing (s).
    pub dt: f64,
    /// Panels per row; the panels fill the grid row by row.
    pub columns: usize,
    /// The panels.
    pub panels: Vec<Panel>,
    /// Panels of one row share their y range (side-by-side comparisons).
    pub share_rows: bool,
    /// Size of one panel in pixels (legend included).
    pub panel_size: (u32, u32),
}

/// Width of the legend column beside a panel (px).
const LEGEND_W: u32 = 118;

/// Line colours (the tab10 palette: distinct on white, no yellow).
const COLORS: [RGBColor; 8] = [
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(44, 160, 44),
    RGBColor(214, 39, 40),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(127, 127, 127),
];

/// The colour of curve `i`.
fn color(i: usize) -> RGBColor {
    COLORS[i % COLORS.len()]
}

const BAND_COLOR: RGBColor = RGBColor(120, 200, 120);

/// Mean and population std at each index over the series that reach it
/// (non-finite samples skipped; NaN where none is left).
pub fn mean_std(series: &[Vec<f64>]) -> Vec<(f64, f64)> {
    let len = series.iter().map(Vec::len).max().unwrap_or(0);
    (0..len)
        .map(|k| {
            let v: Vec<f64> = series
                .iter()
                .filter_map(|s| s.get(k).copied())
                .filter(|v| v.is_finite())
                .collect();
            if v.is_empty() {
                return (f64::NAN, f64::NAN);
            }
            let n = v.len() as f64;
            let m = v.iter().sum::<f64>() / n;
            let var = v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / n;
            (m, var.sqrt())
        })
        .collect()
}

/// Indices grouped by unit, in order of first appearance (an empty unit
/// is a group of its own).
pub fn unit_groups(units: &[String], indices: &[usize]) -> Vec<(String, Vec<usize>)> {
    let mut groups: Vec<(String, Vec<usize>)> = Vec::new();
    for &i in indices {
        let u = units.get(i).cloned().unwrap_or_default();
        match groups.iter_mut().find(|(g, _)| *g == u) {
            Some((_, v)) => v.push(i),
            None => groups.push((u, vec![i])),
        }
    }
    groups
}

/// `what (unit)`, or `what` when the unit is unknown or `1`.
pub fn with_unit(what: &str, unit: &str) -> String {
    if unit.is_empty() || unit == "1" {
        what.to_string()
    } else {
        format!("{what} ({unit})")
    }
}

/// Reference lines for `values[i]` of curves 0.., merged into one
/// black line when every curve has the same value.
pub fn refs_for(values: &[Option<f64>], kind: RefKind) -> Vec<RefLine> {
    let given: Vec<f64> = values.iter().flatten().copied().collect();
    if given.is_empty() {
        return Vec::new();
    }
    if given.len() == values.len() && given.iter().all(|v| *v == given[0]) {
        return vec![RefLine {
            value: given[0],
            kind,
            curve: None,
        }];
    }
    values
        .iter()
        .enumerate()
        .filter_map(|(i, v)| {
            v.map(|value| RefLine {
                value,
                kind,
                curve: Some(i),
            })
        })
        .collect()
}

/// The units of the plant's variables, for the axis labels.
#[derive(Debug, Clone, Default)]
pub struct Units {
    /// One per state ("" when unknown).
    pub states: Vec<String>,
    /// One per control ("" when unknown).
    pub controls: Vec<String>,
}

/// The main run's figures as (file name, SVG text): `states.svg` (one panel
/// per unit: the states, their targets and comfort bands), `controls.svg`
/// (one panel per unit: the applied controls and their bounds) and
/// `loss.svg` (stage cost and training loss).
pub fn run_figures(meta: &RunMeta, units: &Units, runs: &[SeedRun]) -> Vec<(&'static str, String)> {
    // The tracked states (cost weight) and the others apart, then by unit:
    // the vehicle's y (m, to 0) never shares a scale with s (m, to 60).
    let (tracked, free): (Vec<usize>, Vec<usize>) =
        (0..meta.states.len()).partition(|&i| meta.cost.q[i] != 0.0);
    let state_panels = unit_groups(&units.states, &tracked)
        .into_iter()
        .chain(unit_groups(&units.states, &free))
        .map(|(unit, idx)| {
            let mut curves: Vec<Curve> = idx
                .iter()
                .map(|&i| Curve {
                    label: meta.states[i].clone(),
                    series: runs
                        .iter()
                        .map(|r| {
                            let o = &r.outcome;
                            std::iter::once(o.x0.get(i).copied().unwrap_or(f64::NAN))
                                .chain(o.records.iter().map(|s| s.x_next[i]))
                                .collect()
                        })
                        .collect(),
                })
                .collect();
            // A time-varying reference is a curve of its own (no dashed target).
            let referenced = meta.referenced();
            let steps = runs
                .iter()
                .map(|r| r.outcome.records.len())
                .max()
                .unwrap_or(0);
            for &i in idx.iter().filter(|i| referenced.contains(i)) {
                curves.push(Curve {
                    label: format!("{} reference", meta.states[i]),
                    series: vec![(0..=steps).map(|k| meta.target_at(k)[i]).collect()],
                });
            }
            let targets: Vec<Option<f64>> = idx
                .iter()
                .map(|&i| {
                    (meta.cost.q[i] != 0.0 && !referenced.contains(&i)).then(|| meta.cost.target[i])
                })
                .collect();
            let bands: Vec<(f64, f64)> = meta
                .comfort
                .iter()
                .filter(|(i, _)| idx.contains(i))
                .map(|(_, b)| (b.min, b.max))
                .collect();
            let band = bands
                .iter()
                .all(|b| *b == bands[0])
                .then(|| bands.first().copied())
                .flatten();
            Panel::states(names(&meta.states, &idx), &unit, curves, &targets, band)
        })
        .collect();
    let all_controls: Vec<usize> = (0..meta.controls.len()).collect();
    let control_panels = unit_groups(&units.controls, &all_controls)
        .into_iter()
        .map(|(unit, idx)| {
            let curves = idx
                .iter()
                .map(|&j| Curve {
                    label: meta.controls[j].clone(),
                    series: runs
                        .iter()
                        .map(|r| r.outcome.records.iter().map(|s| s.u[j]).collect())
                        .collect(),
                })
                .collect();
            let pick = |v: &[f64]| idx.iter().map(|&j| v[j]).collect::<Vec<_>>();
            Panel::controls(
                names(&meta.controls, &idx),
                &unit,
                curves,
                &pick(&meta.u_min),
                &pick(&meta.u_max),
            )
        })
        .collect();
    let per_step = |f: &dyn Fn(&crate::mpc::StepRecord) -> f64| -> Vec<Vec<f64>> {
        runs.iter()
            .map(|r| r.outcome.records.iter().map(f).collect())
            .collect()
    };
    let loss_panel = |title: &str, label: &str, series: Vec<Vec<f64>>| Panel {
        title: title.into(),
        y_label: format!("{label} (log scale)"),
        curves: vec![Curve {
            label: label.into(),
            series,
        }],
        hold: true,
        legend: true,
        log_y: true,
        ..Panel::default()
    };
    let loss_panels = vec![
        loss_panel(
            "stage cost j(x_k+1, u_k, du_k) of the closed loop",
            "stage cost",
            per_step(&|s| s.stage_cost),
        ),
        loss_panel(
            "training loss: the last optimiser step's loss at each control step",
            "training loss",
            per_step(&|s| s.training_loss),
        ),
    ];
    let figure = |what: &str, panels: Vec<Panel>| Figure {
        title: format!(
            "{} ({}): {what}, mean ± 1 std over {} seed(s)",
            meta.id,
            meta.mode,
            runs.len()
        ),
        dt: meta.dt,
        columns: 1,
        panels,
        share_rows: false,
        panel_size: (820, 260),
    };
    vec![
        ("states.svg", render(&figure("states", state_panels))),
        ("controls.svg", render(&figure("controls", control_panels))),
        ("loss.svg", render(&figure("losses", loss_panels))),
    ]
}

/// The finite (lo, hi) a panel's content spans, if any.
fn extent(p: &Panel) -> Option<(f64, f64)> {
    let values = p
        .curves
        .iter()
        .flat_map(|c| stats(c, p.log_y))
        .filter(|(m, _)| m.is_finite())
        .flat_map(|(m, s)| [m - s, m + s])
        .chain(p.refs.iter().map(|r| y_of(r.value, p.log_y)))
        .chain(
            p.band
                .iter()
                .flat_map(|(a, b)| [y_of(*a, p.log_y), y_of(*b, p.log_y)]),
        )
        .filter(|v| v.is_finite());
    values.fold(None, |acc, v| match acc {
        None => Some((v, v)),
        Some((a, b)) => Some((a.min(v), b.max(v))),
    })
}

/// The SVG text of `fig`; a drawing error gives an SVG that says so
/// rather than no file.
pub fn render(fig: &Figure) -> String {
    let cols = fig.columns.max(1);
    let rows = fig.panels.len().div_ceil(cols).max(1);
    let (pw, ph) = fig.panel_size;
    let size = (pw * cols as u32, 44 + ph * rows as u32);
    let mut ranges: Vec<Option<(f64, f64)>> = fig.panels.iter().map(extent).collect();
    if fig.share_rows {
        for r in 0..rows {
            let span = (r * cols..((r + 1) * cols).min(ranges.len()))
                .filter_map(|i| ranges[i])
                .reduce(|(a, b), (c, d)| (a.min(c), b.max(d)));
            for i in r * cols..((r + 1) * cols).min(ranges.len()) {
                ranges[i] = span;
            }
        }
    }
    // States x_0..x_T end at T dt; held controls u_0..u_T-1 too.
    let t_max = fig
        .panels
        .iter()
        .flat_map(|p| p.curves.iter().map(move |c| (p.hold, c)))
        .flat_map(|(hold, c)| c.series.iter().map(move |s| (hold, s.len())))
        .map(|(hold, n)| if hold { n } else { n.saturating_sub(1) })
        .max()
        .unwrap_or(1)
        .max(1) as f64
        * fig.dt;
    let mut svg = String::new();
    let result = (|| -> Result<(), Box<dyn std::error::Error>> {
        let root = SVGBackend::with_string(&mut svg, size).into_drawing_area();
        root.fill(&WHITE)?;
        let root = root.titled(&fig.title, ("sans-serif", 20))?;
        let areas = root.split_evenly((rows, cols));
        for (i, (p, area)) in fig.panels.iter().zip(&areas).enumerate() {
            let (lo, hi) = ranges[i].unwrap_or((0.0, 1.0));
            draw_panel(p, area, fig.dt, t_max, lo, hi)?;
        }
        root.present()?;
        Ok(())
    })();
    if let Err(e) = result {
        return format!(
            "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"800\" height=\"40\"><text x=\"10\" y=\"25\">plot failed: {}</text></svg>\n",
            e.to_string().replace('&', "&amp;").replace('<', "&lt;")
        );
    }
    svg
}

/// The label of log10-axis tick `v`: 10^v to one significant digit, as a
/// plain decimal between 1e-3 and 1e4 (0.03, 1, 200), else as 1e-5.
fn tick_10(v: f64) -> String {
    let x = 10f64.powf(v);
    if !(1e-3..1e4).contains(&x) {
        return format!("{x:.0e}");
    }
    let digits = (-x.log10().floor()).max(0.0) as usize;
    let p = 10f64.powi(x.log10().floor() as i32);
    format!("{:.*}", digits, (x / p).round() * p)
}

/// The label of linear-axis tick `v` with `digits` decimals, never `-0`.
fn tick_linear(v: f64, digits: usize) -> String {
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

/// A value on the panel's y axis: itself, or log10 of it (NaN if <= 0).
fn y_of(v: f64, log: bool) -> f64 {
    match (log, v > 0.0) {
        (false, _) => v,
        (true, true) => v.log10(),
        (true, false) => f64::NAN,
    }
}

/// Mean and std over seeds on the panel's y axis.
fn stats(c: &Curve, log: bool) -> Vec<(f64, f64)> {
    if !log {
        return mean_std(&c.series);
    }
    let logs: Vec<Vec<f64>> = c
        .series
        .iter()
        .map(|s| s.iter().map(|v| y_of(*v, true)).collect())
        .collect();
    mean_std(&logs)
}

/// (t, mean, std) of a curve on the y axis; with `hold`, each sample as a
/// step over [t_k, t_k+1).
fn points(c: &Curve, dt: f64, hold: bool, log: bool) -> Vec<(f64, f64, f64)> {
    let ms = stats(c, log);
    let mut pts = Vec::new();
    for (k, (m, s)) in ms.into_iter().enumerate() {
        if !m.is_finite() {
            continue;
        }
        let t = k as f64 * dt;
        pts.push((t, m, s));
        if hold {
            pts.push((t + dt, m, s));
        }
    }
    pts
}

fn draw_panel<DB: DrawingBackend>(
    p: &Panel,
    area: &DrawingArea<DB, plotters::coord::Shift>,
    dt: f64,
    t_max: f64,
    lo: f64,
    hi: f64,
) -> Result<(), Box<dyn std::error::Error>>
where
    DB::ErrorType: 'static,
{
    let (w, _) = area.dim_in_pixel();
    let (plot, legend) = if p.legend {
        area.split_horizontally(w.saturating_sub(LEGEND_W))
    } else {
        area.split_horizontally(w)
    };
    let pad = ((hi - lo) * 0.06).max(1e-6 * hi.abs().max(1.0));
    let log = p.log_y;
    let y_fmt = |v: &f64| tick_10(*v);
    let digits = (-((hi - lo + 2.0 * pad) / 6.0).log10().floor()).clamp(0.0, 9.0) as usize;
    let lin_fmt = |v: &f64| tick_linear(*v, digits);
    let mut chart = ChartBuilder::on(&plot)
        .margin(6)
        .margin_right(14)
        .caption(&p.title, ("sans-serif", 15))
        .x_label_area_size(38)
        .y_label_area_size(64)
        .build_cartesian_2d(0.0..t_max, (lo - pad)..(hi + pad))?;
    let mut mesh = chart.configure_mesh();
    mesh.x_desc("time (s)")
        .y_desc(&p.y_label)
        .label_style(("sans-serif", 12))
        .axis_desc_style(("sans-serif", 13))
        .x_labels(8)
        .y_labels(6)
        .light_line_style(BLACK.mix(0.04))
        .bold_line_style(BLACK.mix(0.12));
    if log {
        mesh.y_label_formatter(&y_fmt);
    } else {
        mesh.y_label_formatter(&lin_fmt);
    }
    mesh.draw()?;
    if let Some((a, b)) = p.band {
        chart.draw_series(std::iter::once(Rectangle::new(
            [(0.0, y_of(a, log)), (t_max, y_of(b, log))],
            BAND_COLOR.mix(0.18).filled(),
        )))?;
    }
    for r in &p.refs {
        let style = match r.curve {
            Some(i) => color(i).mix(0.9).stroke_width(1),
            None => BLACK.mix(0.7).stroke_width(1),
        };
        let (dash, gap) = match r.kind {
            RefKind::Target => (8, 5),
            RefKind::Bound => (3, 3),
        };
        chart.draw_series(DashedLineSeries::new(
            [(0.0, y_of(r.value, log)), (t_max, y_of(r.value, log))],
            dash,
            gap,
            style,
        ))?;
    }
    let mut any = false;
    for (i, c) in p.curves.iter().enumerate() {
        let pts = points(c, dt, p.hold, p.log_y);
        if pts.is_empty() {
            continue;
        }
        any = true;
        let col = color(i);
        if pts.iter().any(|(_, _, s)| *s > 0.0) {
            chart.draw_series(std::iter::once(Polygon::new(
                pts.iter()
                    .map(|(t, m, s)| (*t, m + s))
                    .chain(pts.iter().rev().map(|(t, m, s)| (*t, m - s)))
                    .collect::<Vec<_>>(),
                col.mix(0.2).filled(),
            )))?;
        }
        chart.draw_series(LineSeries::new(
            pts.iter().map(|(t, m, _)| (*t, *m)),
            col.stroke_width(2),
        ))?;
    }
    if !any {
        plot.draw(&Text::new(
            "no data",
            (w as i32 / 3, 60),
            ("sans-serif", 14).into_font().color(&BLACK.mix(0.6)),
        ))?;
    }
    if p.legend {
        draw_legend(p, &legend)?;
    }
    Ok(())
}

/// The legend column: one entry per curve, then the references and band.
fn draw_legend<DB: DrawingBackend>(
    p: &Panel,
    area: &DrawingArea<DB, plotters::coord::Shift>,
) -> Result<(), Box<dyn std::error::Error>>
where
    DB::ErrorType: 'static,
{
    let font = ("sans-serif", 12).into_font();
    let mut y = 34;
    let mut entry = |sample: &dyn Fn(i32) -> Result<(), Box<dyn std::error::Error>>,
                     text: &str|
     -> Result<(), Box<dyn std::error::Error>> {
        sample(y)?;
        area.draw(&Text::new(
            text.to_string(),
            (30, y - 6),
            font.clone().color(&BLACK),
        ))?;
        y += 18;
        Ok(())
    };
    for (i, c) in p.curves.iter().enumerate() {
        entry(
            &|y| {
                area.draw(&Rectangle::new(
                    [(2, y - 5), (24, y + 5)],
                    color(i).mix(0.2).filled(),
                ))?;
                area.draw(&PathElement::new(
                    vec![(2, y), (24, y)],
                    color(i).stroke_width(2),
                ))?;
                Ok(())
            },
            &c.label,
        )?;
    }
    let dashed = |y: i32, col: RGBAColor, dash: i32, gap: i32| {
        let mut x = 2;
        while x < 24 {
            area.draw(&PathElement::new(
                vec![(x, y), ((x + dash).min(24), y)],
                col.stroke_width(1),
            ))?;
            x += dash + gap;
        }
        Ok::<(), Box<dyn std::error::Error>>(())
    };
    for (kind, name, dash, gap) in [
        (RefKind::Target, "target", 8, 5),
        (RefKind::Bound, "bounds", 3, 3),
    ] {
        let of_kind: Vec<&RefLine> = p.refs.iter().filter(|r| r.kind == kind).collect();
        if of_kind.is_empty() {
            continue;
        }
        let col = match of_kind[0].curve {
            Some(_) if of_kind.iter().all(|r| r.curve.is_some()) => BLACK.mix(0.45),
            _ => BLACK.mix(0.7),
        };
        let text = if of_kind.iter().all(|r| r.curve.is_some()) {
            format!("{name} (per line)")
        } else {
            name.to_string()
        };
        entry(&|y| dashed(y, col, dash, gap), &text)?;
    }
    if p.band.is_some() {
        entry(
            &|y| {
                area.draw(&Rectangle::new(
                    [(2, y - 5), (24, y + 5)],
                    BAND_COLOR.mix(0.35).filled(),
                ))?;
                Ok(())
            },
            "comfort band",
        )?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn mean_std_skips_missing_and_nan_samples() {
        let b = mean_std(&[vec![1.0, 2.0, f64::NAN], vec![3.0]]);
        assert_eq!(b.len(), 3);
        assert_eq!(b[0], (2.0, 1.0));
        assert_eq!(b[1], (2.0, 0.0));
        assert!(b[2].0.is_nan());
    }

    #[test]
    fn variables_group_by_unit_in_order() {
        let units: Vec<String> = ["m", "m/s", "m", "rad"].map(String::from).into();
        let g = unit_groups(&units, &[0, 1, 2, 3]);
        assert_eq!(
            g,
            vec![
                ("m".to_string(), vec![0, 2]),
                ("m/s".to_string(), vec![1]),
                ("rad".to_string(), vec![3]),
            ]
        );
        assert_eq!(with_unit("state", "degC"), "state (degC)");
        assert_eq!(with_unit("state", "1"), "state");
        let ticks: Vec<String> = [-5.0, -1.5, 0.0, 0.5, 2.3].map(tick_10).into();
        assert_eq!(ticks, ["1e-5", "0.03", "1", "3", "200"]);
        assert_eq!(tick_linear(-1e-17, 1), "0.0");
        assert_eq!(tick_linear(-0.25, 2), "-0.25");
    }

    #[test]
    fn equal_references_merge_into_one_line() {
        let one = refs_for(&[Some(22.0), Some(22.0)], RefKind::Target);
        assert_eq!(one.len(), 1);
        assert_eq!(one[0].curve, None);
        let two = refs_for(&[Some(0.6), None, Some(0.8)], RefKind::Target);
        assert_eq!(
            two.iter().map(|r| r.curve).collect::<Vec<_>>(),
            [Some(0), Some(2)]
        );
    }

    #[test]
    fn render_draws_titles_labels_and_legend() {
        let fig = Figure {
            title: "toy figure".into(),
            dt: 0.5,
            columns: 2,
            panels: vec![
                Panel {
                    title: "left".into(),
                    y_label: with_unit("state", "degC"),
                    curves: vec![Curve {
                        label: "T1".into(),
                        series: vec![vec![18.0, 21.0], vec![18.0, 23.0]],
                    }],
                    refs: refs_for(&[Some(22.0)], RefKind::Target),
                    band: Some((20.0, 24.0)),
                    legend: true,
                    ..Panel::default()
                },
                Panel {
                    title: "right".into(),
                    ..Panel::default()
                },
            ],
            share_rows: true,
            panel_size: (400, 250),
        };
        let svg = render(&fig);
        assert!(svg.starts_with("<svg"), "{svg}");
        for text in [
            "toy figure",
            "left",
            "state (degC)",
            "time (s)",
            "T1",
            "target",
            "comfort band",
            "no data",
        ] {
            assert!(svg.contains(text), "{text} missing");
        }
    }
}
