//! The report's figure: one experiment, its modes side by side. Top row:
//! the states that carry a cost weight; bottom row: the controls scaled to
//! u_j / s_j. Each curve is the mean over seeds with a +-1 std band; dashed
//! lines mark the targets (top) and the bounds (bottom).

use plotters::prelude::*;

use super::Trajectory;
use qimpc::classical::experiments::Experiment;

const PANEL_W: u32 = 380;
const PANEL_H: u32 = 280;

/// Mean and std at each index over the series that reach it.
fn band(series: &[Vec<f64>]) -> Vec<(f64, f64)> {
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
            (
                m,
                (v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / n).sqrt(),
            )
        })
        .collect()
}

struct Curve {
    label: String,
    points: Vec<(f64, f64)>,
}

struct Panel {
    title: String,
    curves: Vec<Curve>,
    refs: Vec<f64>,
}

fn panels(exp: &Experiment, runs: &[Trajectory]) -> [Panel; 2] {
    let weighted: Vec<usize> = (0..exp.states.len())
        .filter(|&i| exp.cost.q[i] != 0.0)
        .collect();
    let states = weighted
        .iter()
        .map(|&i| Curve {
            label: exp.states[i].to_string(),
            points: band(
                &runs
                    .iter()
                    .map(|r| r.states.iter().map(|x| x[i]).collect())
                    .collect::<Vec<_>>(),
            ),
        })
        .collect();
    let controls = (0..exp.controls.len())
        .map(|j| Curve {
            label: format!("{}/{}", exp.controls[j], exp.cost.u_scale[j]),
            points: band(
                &runs
                    .iter()
                    .map(|r| {
                        r.controls
                            .iter()
                            .map(|u| u[j] / exp.cost.u_scale[j])
                            .collect()
                    })
                    .collect::<Vec<_>>(),
            ),
        })
        .collect();
    let mut bounds: Vec<f64> = (0..exp.controls.len())
        .flat_map(|j| {
            let s = exp.cost.u_scale[j];
            [exp.u_min[j] / s, exp.u_max[j] / s]
        })
        .collect();
    bounds.sort_by(f64::total_cmp);
    bounds.dedup();
    let mut targets: Vec<f64> = weighted.iter().map(|&i| exp.cost.target[i]).collect();
    targets.sort_by(f64::total_cmp);
    targets.dedup();
    [
        Panel {
            title: "states".into(),
            curves: states,
            refs: targets,
        },
        Panel {
            title: "controls (scaled)".into(),
            curves: controls,
            refs: bounds,
        },
    ]
}

/// The SVG text; a drawing error gives an SVG that says so.
pub(super) fn side_by_side(exp: &Experiment, modes: &[(&str, Vec<Trajectory>)]) -> String {
    let mut svg = String::new();
    let cols = modes.len().max(1);
    let size = (PANEL_W * cols as u32, 40 + 2 * PANEL_H);
    let result = (|| -> Result<(), Box<dyn std::error::Error>> {
        let root = SVGBackend::with_string(&mut svg, size).into_drawing_area();
        root.fill(&WHITE)?;
        let root = root.titled(
            &format!("{} (mean ± 1 std over seeds)", exp.id),
            ("sans-serif", 18),
        )?;
        let areas = root.split_evenly((2, cols));
        for (c, (name, runs)) in modes.iter().enumerate() {
            let [top, bottom] = panels(exp, runs);
            draw_panel(exp.dt, name, &top, &areas[c])?;
            draw_panel(exp.dt, name, &bottom, &areas[cols + c])?;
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

fn draw_panel<DB: DrawingBackend>(
    dt: f64,
    mode: &str,
    p: &Panel,
    area: &DrawingArea<DB, plotters::coord::Shift>,
) -> Result<(), Box<dyn std::error::Error>>
where
    DB::ErrorType: 'static,
{
    let len = p.curves.iter().map(|c| c.points.len()).max().unwrap_or(1);
    let t_max = (len.saturating_sub(1).max(1)) as f64 * dt;
    let finite = p
        .curves
        .iter()
        .flat_map(|c| c.points.iter())
        .filter(|(m, _)| m.is_finite())
        .flat_map(|(m, s)| [m - s, m + s])
        .chain(p.refs.iter().copied());
    let (mut lo, mut hi) = finite.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
        (a.min(v), b.max(v))
    });
    if !lo.is_finite() || !hi.is_finite() {
        (lo, hi) = (0.0, 1.0);
    }
    let pad = ((hi - lo) * 0.05).max(1e-6);
    let mut chart = ChartBuilder::on(area)
        .margin(8)
        .caption(format!("{mode}: {}", p.title), ("sans-serif", 14))
        .x_label_area_size(36)
        .y_label_area_size(48)
        .build_cartesian_2d(0.0..t_max, (lo - pad)..(hi + pad))?;
    chart
        .configure_mesh()
        .x_desc("time (s)")
        .light_line_style(WHITE.mix(0.0))
        .draw()?;
    for r in &p.refs {
        chart.draw_series(DashedLineSeries::new(
            [(0.0, *r), (t_max, *r)],
            6,
            4,
            BLACK.mix(0.5).stroke_width(1),
        ))?;
    }
    for (i, c) in p.curves.iter().enumerate() {
        let color = Palette99::pick(i).to_rgba();
        let pts: Vec<(f64, f64, f64)> = c
            .points
            .iter()
            .enumerate()
            .filter(|(_, (m, _))| m.is_finite())
            .map(|(k, (m, s))| (k as f64 * dt, *m, *s))
            .collect();
        if pts.iter().any(|(_, _, s)| *s > 0.0) {
            chart.draw_series(std::iter::once(Polygon::new(
                pts.iter()
                    .map(|(t, m, s)| (*t, m + s))
                    .chain(pts.iter().rev().map(|(t, m, s)| (*t, m - s)))
                    .collect::<Vec<_>>(),
                color.mix(0.2).filled(),
            )))?;
        }
        chart
            .draw_series(LineSeries::new(
                pts.iter().map(|(t, m, _)| (*t, *m)),
                color.stroke_width(2),
            ))?
            .label(c.label.clone())
            .legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 16, y)], color.stroke_width(2))
            });
    }
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK.mix(0.3))
        .label_font(("sans-serif", 11))
        .draw()?;
    Ok(())
}
