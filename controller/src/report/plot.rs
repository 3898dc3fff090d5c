//! SVG plots in the paper's figure style: one panel per variable, the mean
//! over seeds as a line and a +-1 std band around it, dashed reference
//! lines (targets, bounds, comfort bands).

use plotters::prelude::*;

use super::{RunMeta, SeedRun};

/// One panel: a mean curve with its band and horizontal reference lines.
struct Panel {
    name: String,
    t: Vec<f64>,
    mean: Vec<f64>,
    std: Vec<f64>,
    refs: Vec<f64>,
}

/// Mean and std at each index over the series that reach it (NaN skipped).
fn band(series: &[Vec<f64>]) -> (Vec<f64>, Vec<f64>) {
    let len = series.iter().map(Vec::len).max().unwrap_or(0);
    (0..len)
        .map(|k| {
            let v: Vec<f64> = series
                .iter()
                .filter_map(|s| s.get(k))
                .copied()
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
        .unzip()
}

fn panel(name: String, dt: f64, series: &[Vec<f64>], refs: Vec<f64>) -> Panel {
    let (mean, std) = band(series);
    let t = (0..mean.len()).map(|k| k as f64 * dt).collect();
    Panel {
        name,
        t,
        mean,
        std,
        refs,
    }
}

/// The plots as (file name, SVG text).
pub fn all(meta: &RunMeta, runs: &[SeedRun]) -> Vec<(&'static str, String)> {
    let states: Vec<Panel> = (0..meta.states.len())
        .map(|i| {
            let series: Vec<Vec<f64>> = runs
                .iter()
                .map(|r| {
                    let o = &r.outcome;
                    std::iter::once(o.x0.get(i).copied().unwrap_or(f64::NAN))
                        .chain(o.records.iter().map(|s| s.x_next[i]))
                        .collect()
                })
                .collect();
            let mut refs = Vec::new();
            if meta.cost.q[i] != 0.0 {
                refs.push(meta.cost.target[i]);
            }
            for (j, b) in &meta.comfort {
                if *j == i {
                    refs.extend([b.min, b.max]);
                }
            }
            panel(meta.states[i].clone(), meta.dt, &series, refs)
        })
        .collect();
    let controls: Vec<Panel> = (0..meta.controls.len())
        .map(|j| {
            let series: Vec<Vec<f64>> = runs
                .iter()
                .map(|r| r.outcome.records.iter().map(|s| s.u[j]).collect())
                .collect();
            panel(
                meta.controls[j].clone(),
                meta.dt,
                &series,
                vec![meta.u_min[j], meta.u_max[j]],
            )
        })
        .collect();
    let loss = vec![
        panel(
            "training loss".into(),
            meta.dt,
            &runs
                .iter()
                .map(|r| r.outcome.records.iter().map(|s| s.training_loss).collect())
                .collect::<Vec<_>>(),
            vec![],
        ),
        panel(
            "stage cost".into(),
            meta.dt,
            &runs
                .iter()
                .map(|r| r.outcome.records.iter().map(|s| s.stage_cost).collect())
                .collect::<Vec<_>>(),
            vec![],
        ),
    ];
    let title = |what: &str| {
        format!(
            "{} ({}), {} seed(s): {what}, mean +- 1 std",
            meta.id,
            meta.mode,
            runs.len()
        )
    };
    vec![
        ("states.svg", draw(&title("states"), &states)),
        ("controls.svg", draw(&title("controls"), &controls)),
        ("loss.svg", draw(&title("loss"), &loss)),
    ]
}

/// Draws the panels stacked vertically; a drawing error yields an SVG that
/// says so rather than no file.
fn draw(title: &str, panels: &[Panel]) -> String {
    let mut svg = String::new();
    let height = 60 + 220 * panels.len().max(1) as u32;
    let result = (|| -> Result<(), Box<dyn std::error::Error>> {
        let root = SVGBackend::with_string(&mut svg, (800, height)).into_drawing_area();
        root.fill(&WHITE)?;
        let root = root.titled(title, ("sans-serif", 18))?;
        let areas = root.split_evenly((panels.len().max(1), 1));
        for (p, area) in panels.iter().zip(areas) {
            draw_panel(p, &area)?;
        }
        root.present()?;
        Ok(())
    })();
    if let Err(e) = result {
        return format!(
            "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"800\" height=\"40\"><text x=\"10\" y=\"25\">plot failed: {}</text></svg>\n",
            e.to_string().replace('<', "&lt;")
        );
    }
    svg
}

fn draw_panel<DB: DrawingBackend>(
    p: &Panel,
    area: &DrawingArea<DB, plotters::coord::Shift>,
) -> Result<(), Box<dyn std::error::Error>>
where
    DB::ErrorType: 'static,
{
    let pts: Vec<(f64, f64, f64)> =
        p.t.iter()
            .zip(&p.mean)
            .zip(&p.std)
            .filter(|((_, m), _)| m.is_finite())
            .map(|((t, m), s)| (*t, *m, *s))
            .collect();
    let t_max = p.t.last().copied().unwrap_or(1.0).max(1e-9);
    let mut lo = pts
        .iter()
        .map(|(_, m, s)| m - s)
        .chain(p.refs.iter().copied())
        .fold(f64::INFINITY, f64::min);
    let mut hi = pts
        .iter()
        .map(|(_, m, s)| m + s)
        .chain(p.refs.iter().copied())
        .fold(f64::NEG_INFINITY, f64::max);
    if !lo.is_finite() || !hi.is_finite() {
        (lo, hi) = (0.0, 1.0);
    }
    let pad = ((hi - lo) * 0.05).max(1e-9);
    let mut chart = ChartBuilder::on(area)
        .margin(8)
        .caption(&p.name, ("sans-serif", 14))
        .x_label_area_size(30)
        .y_label_area_size(60)
        .build_cartesian_2d(0.0..t_max, (lo - pad)..(hi + pad))?;
    chart
        .configure_mesh()
        .x_desc("time (s)")
        .light_line_style(WHITE.mix(0.0))
        .draw()?;
    let fill = BLUE.mix(0.2);
    chart.draw_series(std::iter::once(Polygon::new(
        pts.iter()
            .map(|(t, m, s)| (*t, m + s))
            .chain(pts.iter().rev().map(|(t, m, s)| (*t, m - s)))
            .collect::<Vec<_>>(),
        fill.filled(),
    )))?;
    chart.draw_series(LineSeries::new(
        pts.iter().map(|(t, m, _)| (*t, *m)),
        BLUE.stroke_width(2),
    ))?;
    for r in &p.refs {
        chart.draw_series(DashedLineSeries::new(
            [(0.0, *r), (t_max, *r)],
            6,
            4,
            RED.mix(0.7).stroke_width(1),
        ))?;
    }
    Ok(())
}
