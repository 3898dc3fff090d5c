//! SVG figures in the paper's style, for the main run and for the
//! `report` subcommand alike: a grid of panels over time, each curve the
//! mean over seeds (with a +-1 std band when there are several), targets
//! and references dashed over the traces, control bounds dotted, a shaded
//! comfort band, and a legend outside the data.
//!
//! A caller describes a [`Figure`] (its [`Panel`]s of [`Curve`]s, each
//! curve one series per seed) and [`render`]s it; [`run_figures`] is the
//! main run's set. Variables are grouped into panels by unit
//! ([`unit_groups`]), so one panel never mixes metres with radians, and
//! the tracked states (with a cost weight) come first, apart from the
//! others.
//!
//! The time axis: a closed loop settles in the first few percent of its
//! run, and a control engineer reads two things off it, the transient
//! (rise, overshoot, settling, how the controls saturate) and the steady
//! state (offset, drift, late disturbances). So each panel is a pair on
//! one y scale: the transient, zoomed ([`transient_window`]: twice the 5%
//! settling time), and the whole run with the zoomed window shaded. A
//! log time axis would show the transient too but squeezes the steady
//! state, cannot show t = 0 and is not how step responses are read.
//!
//! Axes are always finite: bounds and values of magnitude 1e300 or more
//! (`DBL_MAX` is "unbounded" to some exporters) are left out, and a bound
//! far from the data is named in the legend rather than squashing the
//! data ([`style::axis_range`]).

use std::ops::Range;

use plotters::coord::Shift;
use plotters::prelude::*;

use super::style::{self, DrawResult, LegendEntry, Swatch};
use super::{RunMeta, SeedRun};

/// One variable: one series per seed, sample k at time k dt.
#[derive(Debug, Clone, Default)]
pub struct Curve {
    /// Legend text.
    pub label: String,
    /// One series per seed (NaN and missing samples are skipped).
    pub series: Vec<Vec<f64>>,
    /// A time-varying reference: drawn dashed in the target colour, over
    /// the traces.
    pub reference: bool,
}

impl Curve {
    /// A trace `label` with one series per seed.
    pub fn new(label: impl Into<String>, series: Vec<Vec<f64>>) -> Curve {
        Curve {
            label: label.into(),
            series,
            reference: false,
        }
    }

    /// A time-varying reference `label` (one series).
    pub fn reference(label: impl Into<String>, series: Vec<f64>) -> Curve {
        Curve {
            label: label.into(),
            series: vec![series],
            reference: true,
        }
    }
}

/// What a reference line marks.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RefKind {
    /// A target x* (dashed).
    Target,
    /// A control bound u_min or u_max (dotted).
    Bound,
}

/// A horizontal reference line.
#[derive(Debug, Clone, PartialEq)]
pub struct RefLine {
    /// Its height.
    pub value: f64,
    /// What it marks.
    pub kind: RefKind,
    /// The curve it belongs to (a target in a dark shade of its colour);
    /// None: all of them (black).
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
    /// Reference lines.
    pub refs: Vec<RefLine>,
    /// A shaded band (low, high), e.g. the comfort band.
    pub band: Option<(f64, f64)>,
    /// Piecewise constant samples: sample k holds over [t_k, t_k+1)
    /// (controls).
    pub hold: bool,
    /// Draw the legend beside the panel (with [`Legend::PerPanel`]).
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
    /// `u_min[j]`, `u_max[j]` dotted (unbounded ones left out).
    pub fn controls(
        title: String,
        unit: &str,
        curves: Vec<Curve>,
        u_min: &[f64],
        u_max: &[f64],
    ) -> Panel {
        let some = |v: &[f64]| {
            v.iter()
                .map(|b| style::is_bounded(*b).then_some(*b))
                .collect::<Vec<_>>()
        };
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

/// Where a figure's legend goes: always outside the data.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Legend {
    /// Beside each panel (panels of different variables).
    #[default]
    PerPanel,
    /// One column at the right of the figure, from the panel with the most
    /// curves (every panel shows the same series, e.g. one per mode, in the
    /// same colours).
    Shared,
}

/// The time axis of a figure.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub enum Zoom {
    /// The transient window of the figure's state panels
    /// ([`transient_window`]).
    #[default]
    Auto,
    /// The transient window of the series that settles first
    /// ([`fastest_transient_window`]).
    Fastest,
    /// The whole run only.
    Off,
    /// The first `t` seconds zoomed, beside the whole run.
    Window(f64),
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
    /// Size of one panel in pixels (its legend included).
    pub panel_size: (u32, u32),
    /// Where the legend goes.
    pub legend: Legend,
    /// The time axis.
    pub zoom: Zoom,
}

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

/// `v` to four significant digits (scientific beyond 1e5 or below 1e-3).
pub fn sig4(v: f64) -> String {
    let a = v.abs();
    if v == 0.0 || !v.is_finite() {
        return format!("{v}");
    }
    if !(1e-3..1e5).contains(&a) {
        return format!("{v:.3e}");
    }
    let d = (3 - a.log10().floor() as i32).clamp(0, 6) as usize;
    format!("{v:.d$}")
}

/// `v` with at most 6 decimals, trailing zeros dropped (2.5, 15).
pub fn short(v: f64) -> String {
    let s = format!("{v:.6}");
    s.trim_end_matches('0').trim_end_matches('.').to_string()
}

/// "3.456" for one value, "3.456 ± 0.1234" (population std) for several,
/// "-" for none.
pub fn mean_std_text(v: &[f64]) -> String {
    match v {
        [] => "-".into(),
        [x] => sig4(*x),
        _ => {
            let n = v.len() as f64;
            let m = v.iter().sum::<f64>() / n;
            let s = (v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / n).sqrt();
            format!("{} ± {}", sig4(m), sig4(s))
        }
    }
}

/// "1 seed", "5 seeds".
pub fn seeds_text(n: usize) -> String {
    if n == 1 {
        "1 seed".into()
    } else {
        format!("{n} seeds")
    }
}

/// The closed-loop cost for a title: `J_cl = 3.456 (1 seed)`, `J_cl =
/// 3.456 ± 0.1234 (mean ± std, 5 seeds)`; `costs` are the seeds that
/// completed, `failed` the others (left out of the figure and said).
pub fn j_cl_text(costs: &[f64], failed: usize) -> String {
    let n = costs.len();
    let mut s = match n {
        0 => "J_cl: no seed completed".to_string(),
        1 => format!("J_cl = {} (1 seed", mean_std_text(costs)),
        _ => format!(
            "J_cl = {} (mean ± std, {}",
            mean_std_text(costs),
            seeds_text(n)
        ),
    };
    if n > 0 {
        if failed > 0 {
            s.push_str(&format!("; {failed} failed, left out"));
        }
        s.push(')');
    } else if failed > 0 {
        s.push_str(&format!(" ({} failed)", seeds_text(failed)));
    }
    s
}

/// The least round number >= `x` (> 0): 1, 1.5, 2, 2.5, 3, 4, 5, 6 or 8
/// times a power of ten.
fn nice_up(x: f64) -> f64 {
    let p = 10f64.powf(x.log10().floor());
    [1.0, 1.5, 2.0, 2.5, 3.0, 4.0, 5.0, 6.0, 8.0, 10.0]
        .into_iter()
        .map(|m| m * p)
        .find(|v| *v >= x * (1.0 - 1e-12))
        .unwrap_or(10.0 * p)
}

/// The first sample index from which `m` stays within 5% of its excursion
/// around its final value (the mean of its last tenth); None when it is
/// too short to tell (fewer than 10 finite samples).
fn settling_index(m: &[f64]) -> Option<usize> {
    let finite: Vec<(usize, f64)> = m
        .iter()
        .copied()
        .enumerate()
        .filter(|(_, v)| style::is_bounded(*v))
        .collect();
    if finite.len() < 10 {
        return None;
    }
    let tail = (finite.len() / 10).max(1);
    let last = &finite[finite.len() - tail..];
    let f = last.iter().map(|(_, v)| v).sum::<f64>() / tail as f64;
    let e = finite
        .iter()
        .map(|(_, v)| (v - f).abs())
        .fold(0.0, f64::max);
    Some(
        finite
            .iter()
            .rev()
            .find(|(_, v)| (v - f).abs() > 0.05 * e)
            .map_or(0, |(k, _)| k + 1),
    )
}

/// The time window that shows the transient of `panels`' states (the
/// panels neither held nor log-scale, and of those the ones with a target
/// when any has one; their traces' means): twice
/// the latest 5% settling time, at least 5 steps, rounded up to a round
/// number of seconds. None when that is over half of `t_end` (the whole run
/// shows the transient) or some curve does not settle.
pub fn transient_window(panels: &[Panel], dt: f64, t_end: f64) -> Option<f64> {
    window(panels, dt, t_end, false)
}

/// [`transient_window`] of the series that settles first, the i-th curve
/// of every panel being series i (a mode of `report`): the zoom shows the
/// fast transients the whole run cannot; the slower ones read off the
/// whole run.
pub fn fastest_transient_window(panels: &[Panel], dt: f64, t_end: f64) -> Option<f64> {
    window(panels, dt, t_end, true)
}

/// The zoom window over the curves of `panels` as one series, or
/// (`per_index`) as series 0, 1, .. by their index in each panel (the
/// series settling first decides).
fn window(panels: &[Panel], dt: f64, t_end: f64, per_index: bool) -> Option<f64> {
    // Per series: the latest settling index, None once a curve of it
    // does not settle.
    let mut latest: Vec<Option<usize>> = Vec::new();
    let states = panels.iter().filter(|p| !p.hold && !p.log_y);
    // Settling means to a target: the states with one decide (a free
    // position ramps forever), the others only when none has one.
    let has_target = |p: &&Panel| {
        p.refs.iter().any(|r| r.kind == RefKind::Target) || p.curves.iter().any(|c| c.reference)
    };
    let targeted: Vec<&Panel> = states.clone().filter(has_target).collect();
    let chosen = if targeted.is_empty() {
        states.collect()
    } else {
        targeted
    };
    for p in chosen {
        for (i, c) in p.curves.iter().enumerate().filter(|(_, c)| !c.reference) {
            let g = if per_index { i } else { 0 };
            if latest.len() <= g {
                latest.resize(g + 1, Some(0));
            }
            let m: Vec<f64> = mean_std(&c.series).into_iter().map(|(m, _)| m).collect();
            latest[g] = latest[g].zip(settling_index(&m)).map(|(a, b)| a.max(b));
        }
    }
    let k = latest.into_iter().flatten().min()?;
    let t = nice_up((2.0 * k as f64 * dt).max(5.0 * dt));
    (t.is_finite() && t > 0.0 && t <= 0.5 * t_end).then_some(t)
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
/// `loss.svg` (stage cost and training loss). J_cl is in every title; the
/// three share one time axis (the states' transient window).
pub fn run_figures(meta: &RunMeta, units: &Units, runs: &[SeedRun]) -> Vec<(&'static str, String)> {
    // The tracked states (cost weight) and the others apart, then by unit:
    // the vehicle's y (m, to 0) never shares a scale with s (m, to 60).
    let (tracked, free): (Vec<usize>, Vec<usize>) =
        (0..meta.states.len()).partition(|&i| meta.cost.q[i] != 0.0);
    let referenced = meta.referenced();
    let steps = runs
        .iter()
        .map(|r| r.outcome.records.len())
        .max()
        .unwrap_or(0);
    let state_panels: Vec<Panel> = unit_groups(&units.states, &tracked)
        .into_iter()
        .chain(unit_groups(&units.states, &free))
        .map(|(unit, idx)| {
            let mut curves: Vec<Curve> = idx
                .iter()
                .map(|&i| {
                    let series = runs
                        .iter()
                        .map(|r| {
                            let o = &r.outcome;
                            std::iter::once(o.x0.get(i).copied().unwrap_or(f64::NAN))
                                .chain(o.records.iter().map(|s| s.x_next[i]))
                                .collect()
                        })
                        .collect();
                    Curve::new(meta.states[i].clone(), series)
                })
                .collect();
            // A time-varying reference is a curve of its own (no constant target).
            for &i in idx.iter().filter(|i| referenced.contains(i)) {
                curves.push(Curve::reference(
                    format!("{} reference", meta.states[i]),
                    (0..=steps).map(|k| meta.target_at(k)[i]).collect(),
                ));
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
                .map(|&j| {
                    Curve::new(
                        meta.controls[j].clone(),
                        runs.iter()
                            .map(|r| r.outcome.records.iter().map(|s| s.u[j]).collect())
                            .collect(),
                    )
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
        curves: vec![Curve::new(label, series)],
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
    let completed: Vec<f64> = runs
        .iter()
        .filter(|r| r.outcome.error.is_none())
        .map(|r| r.outcome.closed_loop_cost())
        .collect();
    let j_cl = j_cl_text(&completed, runs.len() - completed.len());
    let t_end = steps.max(1) as f64 * meta.dt;
    let zoom = transient_window(&state_panels, meta.dt, t_end).map_or(Zoom::Off, Zoom::Window);
    let lines = if runs.len() > 1 {
        "; lines: mean, bands: ± 1 std"
    } else {
        ""
    };
    let figure = |what: &str, panels: Vec<Panel>| Figure {
        title: format!("{} ({}): {what}; {j_cl}{lines}", meta.id, meta.mode),
        dt: meta.dt,
        columns: 1,
        panels,
        panel_size: (1100, 300),
        legend: Legend::PerPanel,
        zoom,
    };
    vec![
        ("states.svg", render(&figure("states", state_panels))),
        ("controls.svg", render(&figure("controls", control_panels))),
        ("loss.svg", render(&figure("losses", loss_panels))),
    ]
}

/// Height of the figure title (px).
const TITLE_H: u32 = 50;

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

/// (t, mean, std) of a curve at one time, on the y axis.
type Sample = (f64, f64, f64);

/// The samples of a curve; with `hold`, each sample as a step over
/// [t_k, t_k+1).
fn points(c: &Curve, dt: f64, hold: bool, log: bool) -> Vec<Sample> {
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

/// What a panel's y axis covers and which of its reference lines it draws.
struct Layout<'a> {
    /// The y range.
    y: Range<f64>,
    /// The reference lines on the axis.
    refs: Vec<&'a RefLine>,
    /// The bounds left off it (too far from the data), on the y axis.
    off_axis: Vec<f64>,
}

/// `b` is close enough to the data span `data` to share its axis: the
/// axis with it is at most 10 times the data's span (or magnitude, for
/// constant data).
fn near(b: f64, data: Option<(f64, f64)>) -> bool {
    let Some((lo, hi)) = data else {
        return true;
    };
    let base = if hi > lo { hi - lo } else { lo.abs().max(1.0) };
    hi.max(b) - lo.min(b) <= 10.0 * base
}

/// The y axis of `p`: its data (means +- std, references), its targets
/// and band, and the bounds near the data ([`near`]); unbounded values
/// never (see [`style::axis_range`]).
fn layout(p: &Panel) -> Layout<'_> {
    let log = p.log_y;
    let data: Vec<f64> = p
        .curves
        .iter()
        .flat_map(|c| stats(c, log))
        .filter(|(m, _)| m.is_finite())
        .flat_map(|(m, s)| [m - s, m + s])
        .collect();
    let data_span = style::span(data.iter().copied());
    let mut refs = Vec::new();
    let mut off_axis = Vec::new();
    for r in &p.refs {
        let v = y_of(r.value, log);
        if !style::is_bounded(v) {
            continue;
        }
        if r.kind == RefKind::Bound && !near(v, data_span) {
            off_axis.push(v);
        } else {
            refs.push(r);
        }
    }
    let band = p
        .band
        .iter()
        .flat_map(|(a, b)| [y_of(*a, log), y_of(*b, log)]);
    let (lo, hi) = style::axis_range(
        data.iter()
            .copied()
            .chain(refs.iter().map(|r| y_of(r.value, log)))
            .chain(band),
        0.06,
    );
    Layout {
        y: lo..hi,
        refs,
        off_axis,
    }
}

/// A dark shade of `c` (a curve's own target).
fn dark(c: RGBColor) -> RGBColor {
    RGBColor(c.0 / 2, c.1 / 2, c.2 / 2)
}

/// The colour of target line `r`.
fn target_color(r: &RefLine) -> RGBColor {
    r.curve
        .map_or(style::TARGET_COLOR, |i| dark(style::color(i)))
}

/// The trace swatch of curve `i` of `c`: with its std band when it has
/// several seeds.
fn trace_swatch(i: usize, c: &Curve) -> Swatch {
    if c.series.len() > 1 {
        Swatch::LineBand(style::color(i))
    } else {
        Swatch::Line(style::color(i), 2, None)
    }
}

/// The legend of `p`: its traces, references, targets, bounds, band and,
/// with a zoom, the shaded window.
fn legend_entries(p: &Panel, zoomed: bool) -> Vec<LegendEntry> {
    let lay = layout(p);
    let mut e: Vec<LegendEntry> = p
        .curves
        .iter()
        .enumerate()
        .filter(|(_, c)| !c.reference)
        .map(|(i, c)| LegendEntry::new(c.label.clone(), trace_swatch(i, c)))
        .collect();
    let target = |c: RGBColor| Swatch::Line(c, 2, Some(style::TARGET_DASH));
    let bound = Swatch::Line(style::BOUND_COLOR, 2, Some(style::BOUND_DASH));
    for c in p.curves.iter().filter(|c| c.reference) {
        e.push(LegendEntry::new(
            c.label.clone(),
            target(style::TARGET_COLOR),
        ));
    }
    for r in lay.refs.iter().filter(|r| r.kind == RefKind::Target) {
        let label = match r.curve.and_then(|i| p.curves.get(i)) {
            Some(c) => format!("{} target", c.label),
            None => "target".into(),
        };
        if !e.iter().any(|x| x.label == label) {
            e.push(LegendEntry::new(label, target(target_color(r))));
        }
    }
    if lay.refs.iter().any(|r| r.kind == RefKind::Bound) {
        e.push(LegendEntry::new("bounds", bound));
    }
    for v in &lay.off_axis {
        e.push(LegendEntry::new(
            format!("bound {} off axis", sig4(*v)),
            bound,
        ));
    }
    if p.band.is_some() {
        e.push(LegendEntry::new(
            "comfort band",
            Swatch::Fill(style::BAND_COLOR, 0.35),
        ));
    }
    if zoomed {
        e.push(LegendEntry::new(
            "zoomed at left",
            Swatch::Fill(BLACK, 0.08),
        ));
    }
    e
}

/// The figure's one legend ([`Legend::Shared`]): the traces of the panel
/// with the most, then every other entry of any panel once.
fn shared_legend(fig: &Figure, zoomed: bool) -> Vec<LegendEntry> {
    let traces = |p: &Panel| p.curves.iter().filter(|c| !c.reference).count();
    let Some(first) = fig.panels.iter().max_by_key(|p| traces(p)) else {
        return Vec::new();
    };
    let mut e: Vec<LegendEntry> = legend_entries(first, zoomed)
        .into_iter()
        .take(traces(first))
        .collect();
    for p in &fig.panels {
        for x in legend_entries(p, zoomed).into_iter().skip(traces(p)) {
            if !e.iter().any(|y| y.label == x.label) {
                e.push(x);
            }
        }
    }
    e
}

/// The time the figure spans: states x_0..x_T end at T dt; held controls
/// u_0..u_T-1 too (1 s when it has no samples or dt is not usable).
fn t_end(fig: &Figure) -> f64 {
    let n = fig
        .panels
        .iter()
        .flat_map(|p| p.curves.iter().map(move |c| (p.hold, c)))
        .flat_map(|(hold, c)| c.series.iter().map(move |s| (hold, s.len())))
        .map(|(hold, n)| if hold { n } else { n.saturating_sub(1) })
        .max()
        .unwrap_or(1)
        .max(1);
    let t = n as f64 * fig.dt;
    if style::is_bounded(t) && t > 0.0 {
        t
    } else {
        1.0
    }
}

/// The SVG text of `fig`; a drawing error gives an SVG that says so
/// rather than no file.
pub fn render(fig: &Figure) -> String {
    let cols = fig.columns.max(1);
    let rows = fig.panels.len().div_ceil(cols).max(1);
    let (pw, ph) = fig.panel_size;
    let t_end = t_end(fig);
    let zoom = match fig.zoom {
        Zoom::Auto => transient_window(&fig.panels, fig.dt, t_end),
        Zoom::Fastest => fastest_transient_window(&fig.panels, fig.dt, t_end),
        Zoom::Off => None,
        Zoom::Window(t) => (t > 0.0 && t < t_end).then_some(t),
    };
    let shared = (fig.legend == Legend::Shared).then(|| shared_legend(fig, zoom.is_some()));
    let lw = shared.as_deref().map_or(0, style::legend_width);
    let size = (pw * cols as u32 + lw, TITLE_H + ph * rows as u32);
    let mut svg = String::new();
    let result = (|| -> DrawResult {
        let root = SVGBackend::with_string(&mut svg, size).into_drawing_area();
        root.fill(&WHITE)?;
        let root = root.titled(&fig.title, (style::FONT, style::TITLE_PX))?;
        let (grid, legend) = root.split_horizontally(size.0 - lw);
        let ctx = Ctx {
            dt: fig.dt,
            t_end,
            zoom,
            legend: shared.is_none(),
        };
        for (p, area) in fig.panels.iter().zip(grid.split_evenly((rows, cols))) {
            draw_panel(p, &area, &ctx)?;
        }
        if let Some(entries) = &shared {
            style::draw_legend(&legend, entries, 40)?;
        }
        root.present()?;
        Ok(())
    })();
    match result {
        Ok(()) => svg,
        Err(e) => style::failed_svg(&e),
    }
}

/// What every panel of a figure shares.
struct Ctx {
    /// Sample spacing (s).
    dt: f64,
    /// The end of the time axis (s).
    t_end: f64,
    /// The zoomed transient window (s).
    zoom: Option<f64>,
    /// Each panel draws its own legend.
    legend: bool,
}

fn draw_panel<DB: DrawingBackend>(p: &Panel, area: &DrawingArea<DB, Shift>, ctx: &Ctx) -> DrawResult
where
    DB::ErrorType: 'static,
{
    let entries = legend_entries(p, ctx.zoom.is_some());
    let (w, _) = area.dim_in_pixel();
    let lw = if ctx.legend && p.legend {
        style::legend_width(&entries).min(w / 2)
    } else {
        0
    };
    let (body, legend) = area.split_horizontally(w - lw);
    let body = if p.title.is_empty() {
        body
    } else {
        body.titled(&p.title, (style::FONT, style::CAPTION_PX))?
    };
    let lay = layout(p);
    let any = match ctx.zoom {
        Some(tz) => {
            let (bw, _) = body.dim_in_pixel();
            let (left, right) = body.split_horizontally(bw / 2);
            let first = format!("time (s), first {} s", short(tz));
            let a = draw_chart(p, &lay, &left, 0.0..tz, ctx.dt, &first, None)?;
            draw_chart(
                p,
                &lay,
                &right,
                0.0..ctx.t_end,
                ctx.dt,
                "time (s), whole run",
                Some(tz),
            )?;
            a
        }
        None => draw_chart(p, &lay, &body, 0.0..ctx.t_end, ctx.dt, "time (s)", None)?,
    };
    if !any {
        body.draw(&Text::new(
            "no data",
            (w as i32 / 3, 60),
            (style::FONT, style::CAPTION_PX)
                .into_font()
                .color(&BLACK.mix(0.6)),
        ))?;
    }
    if lw > 0 {
        style::draw_legend(&legend, &entries, 40)?;
    }
    Ok(())
}

/// One chart of `p` over time `x`, in this order: band, zoom shade, std
/// bands, traces, then bounds, references and targets over them. With
/// `shade`, [0, shade] is shaded (the zoomed window). Returns whether any
/// trace had data.
fn draw_chart<DB: DrawingBackend>(
    p: &Panel,
    lay: &Layout,
    area: &DrawingArea<DB, Shift>,
    x: Range<f64>,
    dt: f64,
    x_desc: &str,
    shade: Option<f64>,
) -> Result<bool, Box<dyn std::error::Error>>
where
    DB::ErrorType: 'static,
{
    let log = p.log_y;
    let mut chart = style::chart(area, "", x, lay.y.clone())?;
    style::mesh(&mut chart, x_desc, &p.y_label, log)?;
    let (x, y) = (chart.x_range(), chart.y_range());
    let cy = |v: f64| v.clamp(y.start, y.end);
    if let Some((a, b)) = p.band {
        let (a, b) = (y_of(a, log), y_of(b, log));
        if style::is_bounded(a) && style::is_bounded(b) {
            chart.draw_series(std::iter::once(Rectangle::new(
                [(x.start, cy(a)), (x.end, cy(b))],
                style::BAND_COLOR.mix(0.18).filled(),
            )))?;
        }
    }
    if let Some(tz) = shade {
        chart.draw_series(std::iter::once(Rectangle::new(
            [(x.start, y.start), (tz.min(x.end), y.end)],
            BLACK.mix(0.05).filled(),
        )))?;
    }
    let traces: Vec<(usize, &Curve, Vec<Sample>)> = p
        .curves
        .iter()
        .enumerate()
        .map(|(i, c)| (i, c, points(c, dt, p.hold, log)))
        .collect();
    let line = |pts: &[Sample], f: fn(&Sample) -> f64| {
        let v: Vec<(f64, f64)> = pts.iter().map(|q| (q.0, f(q))).collect();
        style::clip(&v, &x, &y)
    };
    for (i, c, pts) in traces.iter().filter(|t| !t.1.reference) {
        if c.series.len() > 1 && pts.iter().any(|q| q.2 > 0.0) {
            let upper = line(pts, |q| q.1 + q.2);
            let lower = line(pts, |q| q.1 - q.2);
            chart.draw_series(std::iter::once(Polygon::new(
                upper
                    .into_iter()
                    .chain(lower.into_iter().rev())
                    .collect::<Vec<_>>(),
                style::color(*i).mix(0.2).filled(),
            )))?;
        }
    }
    let mut any = false;
    for (i, _, pts) in traces.iter().filter(|t| !t.1.reference) {
        let mean = line(pts, |q| q.1);
        any |= !pts.is_empty();
        chart.draw_series(LineSeries::new(mean, style::color(*i).stroke_width(2)))?;
    }
    let level = |v: f64| vec![(x.start, v), (x.end, v)];
    let (bd, bg) = style::BOUND_DASH;
    for r in lay.refs.iter().filter(|r| r.kind == RefKind::Bound) {
        chart.draw_series(DashedLineSeries::new(
            level(y_of(r.value, log)),
            bd,
            bg,
            style::BOUND_COLOR.stroke_width(2),
        ))?;
    }
    let (td, tg) = style::TARGET_DASH;
    for (_, _, pts) in traces.iter().filter(|t| t.1.reference) {
        chart.draw_series(DashedLineSeries::new(
            line(pts, |q| q.1),
            td,
            tg,
            style::TARGET_COLOR.stroke_width(2),
        ))?;
    }
    for r in lay.refs.iter().filter(|r| r.kind == RefKind::Target) {
        chart.draw_series(DashedLineSeries::new(
            level(y_of(r.value, log)),
            td,
            tg,
            target_color(r).stroke_width(2),
        ))?;
    }
    Ok(any)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::report::tests::{meta, run};

    /// `f()` on a thread, failing the test (not hanging it) when it takes
    /// over `secs` seconds.
    fn within<T: Send + 'static>(secs: u64, f: impl FnOnce() -> T + Send + 'static) -> T {
        let (tx, rx) = std::sync::mpsc::channel();
        std::thread::spawn(move || {
            let _ = tx.send(f());
        });
        rx.recv_timeout(std::time::Duration::from_secs(secs))
            .unwrap_or_else(|_| panic!("plotting did not finish within {secs} s"))
    }

    /// The `stroke="#RRGGBB"` attribute of `c` in plotters' SVG.
    fn stroke(c: RGBColor) -> String {
        format!("stroke=\"#{:02X}{:02X}{:02X}\"", c.0, c.1, c.2)
    }

    /// x_k = 22 - 4 exp(-k / 5), k = 0..=steps: settles (5%) by k = 15.
    fn settling(steps: usize) -> Vec<f64> {
        (0..=steps)
            .map(|k| 22.0 - 4.0 * (-(k as f64) / 5.0).exp())
            .collect()
    }

    /// One seed of `meta()` over `steps` steps of the settling response.
    fn settling_run(seed: u64, steps: usize, offset: f64) -> SeedRun {
        let xs: Vec<f64> = settling(steps).iter().map(|x| x + offset).collect();
        let us: Vec<f64> = (0..steps)
            .map(|k| if k < 10 { 10.0 } else { 6.0 })
            .collect();
        run(seed, &xs, &us)
    }

    fn units() -> Units {
        Units {
            states: vec!["degC".into()],
            controls: vec!["W".into()],
        }
    }

    /// `svg` has a text element reading `text` (plotters writes it on a
    /// line of its own).
    pub(crate) fn has_text(svg: &str, text: &str) -> bool {
        svg.contains(&format!(">\n{text}\n</text>"))
    }

    fn svg_of<'a>(figs: &'a [(&str, String)], name: &str) -> &'a str {
        &figs.iter().find(|(n, _)| *n == name).unwrap().1
    }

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
    fn j_cl_reads_as_one_seed_or_mean_and_std() {
        assert_eq!(j_cl_text(&[3.45678], 0), "J_cl = 3.457 (1 seed)");
        assert_eq!(
            j_cl_text(&[1.0, 3.0], 1),
            "J_cl = 2.000 ± 1.000 (mean ± std, 2 seeds; 1 failed, left out)"
        );
        assert_eq!(
            j_cl_text(&[], 2),
            "J_cl: no seed completed (2 seeds failed)"
        );
        assert_eq!(sig4(123456.0), "1.235e5");
        assert_eq!(sig4(0.012345), "0.01235");
    }

    #[test]
    fn the_transient_window_covers_the_settling_time() {
        let panel = |series: Vec<f64>| Panel {
            curves: vec![Curve::new("x", vec![series])],
            ..Panel::default()
        };
        // 5% settling at k = 15 (1.5 s): twice that.
        let settles = [panel(settling(200))];
        assert_eq!(transient_window(&settles, 0.1, 20.0), Some(3.0));
        // At dt = 0.13: 3.9 s, rounded up to 4 s.
        assert_eq!(transient_window(&settles, 0.13, 26.0), Some(4.0));
        // Slow: settled only after half the run, no zoom.
        assert_eq!(transient_window(&settles, 0.1, 5.0), None);
        // Never settles (a sine): no zoom.
        let sine = [panel((0..=200).map(|k| (k as f64 / 7.0).sin()).collect())];
        assert_eq!(transient_window(&sine, 0.1, 20.0), None);
        // Held and log panels (controls, losses) do not decide it.
        let mut held = panel((0..=200).map(|k| (k as f64 / 7.0).sin()).collect());
        held.hold = true;
        assert_eq!(
            transient_window(&[panel(settling(200)), held], 0.1, 20.0),
            Some(3.0)
        );
        // A state without a target (a ramp) does not hold the zoom back.
        let mut targeted = panel(settling(200));
        targeted.refs = refs_for(&[Some(22.0)], RefKind::Target);
        let ramp = panel((0..=200).map(|k| k as f64).collect());
        assert_eq!(
            transient_window(&[targeted, ramp.clone()], 0.1, 20.0),
            Some(3.0)
        );
        assert_eq!(transient_window(&[ramp], 0.1, 20.0), None);
        // Two series (modes), one settling, one not: the fastest decides.
        let both = |first: Vec<f64>| Panel {
            curves: vec![
                Curve::new("slow", vec![first]),
                Curve::new("fast", vec![settling(200)]),
            ],
            ..Panel::default()
        };
        let modes = [both((0..=200).map(|k| (k as f64 / 7.0).sin()).collect())];
        assert_eq!(transient_window(&modes, 0.1, 20.0), None);
        assert_eq!(fastest_transient_window(&modes, 0.1, 20.0), Some(3.0));
        // A series settles with its latest curve: each settles at k = 30
        // in one of the panels (6 s), though each settles at 15 in the other.
        let slow: Vec<f64> = settling(200).iter().flat_map(|x| [*x, *x]).collect();
        let a = both(slow.clone());
        let mut b = both(settling(200));
        b.curves[1].series[0] = slow;
        assert_eq!(fastest_transient_window(&[a, b], 0.1, 40.0), Some(6.0));
    }

    #[test]
    fn one_seed_figures_have_j_cl_units_a_zoom_and_no_std_band() {
        let figs = run_figures(&meta(), &units(), &[settling_run(0, 80, 0.0)]);
        let states = svg_of(&figs, "states.svg");
        let controls = svg_of(&figs, "controls.svg");
        for svg in [states, controls, svg_of(&figs, "loss.svg")] {
            assert!(svg.contains("J_cl = ") && svg.contains("(1 seed)"), "{svg}");
            assert!(!svg.contains("seed(s)") && !svg.contains("1 std"), "{svg}");
            assert!(!svg.contains("<polygon"), "a std band with one seed");
            // dt 0.5, settled at k = 15 (7.5 s): the first 15 s beside all 40 s.
            assert!(svg.contains("time (s), first 15 s"), "{svg}");
            assert!(!svg.contains("mean"), "{svg}");
            assert!(svg.contains("time (s), whole run"), "{svg}");
        }
        assert!(states.contains("state (degC)") && states.contains("comfort band"));
        assert!(controls.contains("control (W)") && has_text(controls, "bounds"));
    }

    #[test]
    fn several_seeds_draw_std_bands_and_the_mean_j_cl() {
        let runs = [settling_run(0, 80, 0.0), settling_run(1, 80, 0.5)];
        let figs = run_figures(&meta(), &units(), &runs);
        let states = svg_of(&figs, "states.svg");
        assert!(states.contains("<polygon"), "no std band");
        assert!(states.contains("(mean ± std, 2 seeds)"), "{states}");
        assert!(states.contains("bands: ± 1 std"), "{states}");
    }

    #[test]
    fn targets_references_and_bounds_are_drawn_over_the_traces() {
        let x = settling(60);
        let panels = vec![
            Panel {
                // A shared target (black) and a time-varying reference.
                title: "P0".into(),
                curves: vec![
                    Curve::new("T1", vec![x.clone()]),
                    Curve::reference("T1 reference", x.iter().map(|_| 22.0).collect()),
                ],
                refs: refs_for(&[Some(22.0)], RefKind::Target),
                legend: true,
                ..Panel::default()
            },
            Panel {
                // Per-curve targets (a dark shade of the curve's colour).
                title: "P1".into(),
                curves: vec![
                    Curve::new("a", vec![x.clone()]),
                    Curve::new("b", vec![x.iter().map(|v| v - 1.0).collect()]),
                ],
                refs: refs_for(&[Some(22.0), Some(21.0)], RefKind::Target),
                legend: true,
                ..Panel::default()
            },
            Panel::controls(
                "P2".into(),
                "W",
                vec![Curve::new("u", vec![x.clone()])],
                &[18.0],
                &[22.0],
            ),
        ];
        let mut fig = Figure {
            title: "order".into(),
            dt: 0.1,
            columns: 1,
            panels,
            panel_size: (900, 250),
            legend: Legend::PerPanel,
            zoom: Zoom::Off,
        };
        let with_legends = render(&fig);
        for label in ["T1 reference", "target", "a target", "b target", "bounds"] {
            assert!(has_text(&with_legends, label), "{label} missing");
        }
        // Without legends, the SVG of a panel is its caption then its chart
        // (mesh, traces, then what goes over them).
        for p in &mut fig.panels {
            p.legend = false;
        }
        let svg = render(&fig);
        let part = |i: usize| {
            let from = svg.find(&format!(">\nP{i}\n<")).unwrap();
            let to = svg.find(&format!(">\nP{}\n<", i + 1)).unwrap_or(svg.len());
            &svg[from..to]
        };
        let last = |text: &str, c: RGBColor| text.rfind(&stroke(c)).unwrap_or(0);
        let (c0, c1) = (style::color(0), style::color(1));
        let black = style::TARGET_COLOR;
        assert!(last(part(0), black) > last(part(0), c0), "target under T1");
        let p1 = part(1);
        assert!(p1.find(&stroke(dark(c0))).unwrap() > last(p1, c0).max(last(p1, c1)));
        assert!(
            last(part(2), style::BOUND_COLOR) > last(part(2), c0),
            "bounds under u"
        );
    }

    #[test]
    fn dbl_max_bounds_leave_the_axis_to_the_data_and_plot_in_finite_time() {
        // The structural part: the axis spans the data, not the bounds.
        let max = f64::MAX;
        let x: Vec<f64> = (0..50).map(|k| (k % 7) as f64).collect();
        let p = Panel::controls(
            "u".into(),
            "W",
            vec![Curve::new("u", vec![x])],
            &[-max],
            &[max],
        );
        assert!(p.refs.is_empty(), "DBL_MAX is no bound: {:?}", p.refs);
        let mut far = p.clone();
        far.refs = refs_for(&[Some(0.0), Some(1e6)], RefKind::Bound);
        let lay = layout(&far);
        assert!(lay.y.start > -1.0 && lay.y.end < 7.5, "{:?}", lay.y);
        assert_eq!(lay.off_axis, [1e6]);
        assert!(
            legend_entries(&far, false)
                .iter()
                .any(|e| e.label == "bound 1.000e6 off axis")
        );
        // A state diverging to 1e305 next to bounded ones, and the real
        // plot: the main run's figures with DBL_MAX control bounds.
        let mut huge = p.clone();
        huge.curves[0].series[0][40] = 1e305;
        assert!(layout(&huge).y.end < 10.0);
        let mut m = meta();
        (m.u_min, m.u_max) = (vec![-max], vec![max]);
        let figs = within(120, move || {
            let mut runs = vec![settling_run(0, 80, 0.0)];
            runs[0].outcome.records[3].u = vec![max];
            run_figures(&m, &units(), &runs)
        });
        let controls = svg_of(&figs, "controls.svg");
        assert!(
            !controls.contains("plot failed") && controls.contains("<polyline"),
            "{controls}"
        );
        assert!(
            !controls.contains("e308"),
            "an unbounded bound is named: {controls}"
        );
        let svg = within(120, move || {
            render(&Figure {
                title: "huge".into(),
                dt: 0.1,
                columns: 1,
                panels: vec![p, huge],
                panel_size: (600, 200),
                legend: Legend::Shared,
                zoom: Zoom::Auto,
            })
        });
        assert!(!svg.contains("plot failed"), "{svg}");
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
                    curves: vec![Curve::new("T1", vec![vec![18.0, 21.0], vec![18.0, 23.0]])],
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
            panel_size: (400, 250),
            legend: Legend::PerPanel,
            zoom: Zoom::Auto,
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
