//! `cargo xtask scale`: the paper's Proposition 2 on the `building<N>`
//! family (N = 3, 8, 16, 24 zones): receding QI-MPC with each policy design,
//! online (Algorithm 1) and the classical NMPC, against N.
//!
//! Every run is one release `qimpc-cosim` process on `models/building<N>.fmu`
//! with a config written from `models/building<N>.toml` whose `[policy]`
//! names the design; the peak RSS of each process comes from `wait4`. Seeds
//! run one after another inside a process (`RAYON_NUM_THREADS=1`), so the
//! time per control step is one core's. One qubit per zone runs in closed
//! loop up to [`MAX_QUBIT_PER_STATE`] zones only: a receding control step is
//! about 230 circuit executions, which at 16 qubits (L = 4) took 35-140 ms
//! each on this shared machine, 8-30 s per control step, hours for 5 seeds
//! of 200 steps. Its circuit alone (forward + VJP, peak RSS) is measured at
//! every N, 24 qubits included, so the table shows what the closed loop
//! would cost.
//!
//! Writes `README.md` (the table), `scale.json` (every number) and
//! `scale.svg` (J_cl / classical, time per control step, circuit executions
//! per control step and peak RSS against N) into a new, untracked
//! `results/scale/runs/<run-id>/` (`results/scale/runs/latest`: the newest),
//! the runs inside it; the tracked copies in `results/scale/` (the figures
//! the README quotes) are rewritten only with `--update-docs`.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::Instant;

use anyhow::{Context, bail};
use plotters::prelude::*;
use serde_json::json;

use crate::{demo, fmus};

/// The zone counts of the family.
const ZONES: [usize; 4] = [3, 8, 16, 24];

/// The most zones the one-qubit-per-zone circuit is run with.
pub const MAX_QUBIT_PER_STATE: usize = 8;

/// A policy design: its name and the `[policy]` lines that select it.
struct Design {
    name: &'static str,
    lines: fn(usize) -> String,
}

const DESIGNS: [Design; 3] = [
    Design {
        name: "qubit-per-zone",
        lines: |n| {
            format!(
                "design = \"qubit-per-state\"\nqubits = {n}\nlayers = 4\nentangler = \"chain\"\n"
            )
        },
    },
    Design {
        name: "amplitude",
        lines: |_| "design = \"amplitude\"\nlayers = 6\nentangler = \"ring\"\n".into(),
    },
    Design {
        name: "blocks",
        lines: |_| {
            "design = \"blocks\"\nblock = 4\nhalo = 1\nlayers = 4\nentangler = \"ring\"\n".into()
        },
    },
];

/// What one run measured.
#[derive(Debug, Clone)]
struct Row {
    zones: usize,
    run: String,
    qubits: String,
    params: usize,
    j_mean: f64,
    j_std: f64,
    seeds: usize,
    failed: usize,
    step_ms: f64,
    executions_per_step: f64,
    peak_mib: f64,
    wall_s: f64,
    /// the policy circuit alone (`qimpc-cosim circuit --bench`): seconds of
    /// one forward + VJP, and the peak RSS of that process (MiB)
    vjp_s: Option<f64>,
    circuit_mib: Option<f64>,
}

/// The task: `--seeds K` (default 5), `--zones 3,8,...` (default all four),
/// `--update-docs` (also rewrite the tracked `results/scale/` files).
pub fn task(root: &Path, args: &[String]) -> anyhow::Result<()> {
    let (mut seeds, mut zones) = (5usize, ZONES.to_vec());
    let mut update_docs = false;
    let mut it = args.iter();
    while let Some(flag) = it.next() {
        if flag == "--update-docs" {
            update_docs = true;
            continue;
        }
        let value = it.next().with_context(|| format!("{flag} needs a value"))?;
        match flag.as_str() {
            "--seeds" => {
                seeds = value
                    .parse()
                    .ok()
                    .filter(|&s| s >= 1)
                    .with_context(|| format!("--seeds: `{value}` is not a count >= 1"))?
            }
            "--zones" => {
                zones = value
                    .split(',')
                    .map(|v| {
                        v.parse()
                            .ok()
                            .filter(|n| ZONES.contains(n))
                            .with_context(|| format!("--zones: `{v}` is not one of 3, 8, 16, 24"))
                    })
                    .collect::<anyhow::Result<_>>()?
            }
            _ => bail!("scale takes --seeds K, --zones N,... and --update-docs (got `{flag}`)"),
        }
    }
    ensure_building_fmus(root)?;
    let bin = demo::build_cosim(root)?;
    // The tracked results/scale/{README.md,scale.json,scale.svg} document the
    // figures of the README; a run writes a folder of its own (untracked) and
    // replaces them only when asked (--update-docs).
    let out = crate::runs::new_run_dir(&root.join("results/scale/runs"))?;
    let runs = out.join("runs");
    std::fs::create_dir_all(&runs)?;
    let mut rows = Vec::new();
    for &n in &zones {
        let base = root.join("models").join(format!("building{n}.toml"));
        let text = std::fs::read_to_string(&base)
            .with_context(|| format!("cannot read {}", base.display()))?;
        let mut plan: Vec<(String, String, String, usize)> = vec![
            ("classical".into(), "classical".into(), text.clone(), 1),
            ("online".into(), "online".into(), text.clone(), seeds),
        ];
        for d in &DESIGNS {
            if d.name == "qubit-per-zone" && n > MAX_QUBIT_PER_STATE {
                continue;
            }
            let config = with_policy(&text, &(d.lines)(n))?;
            plan.push((
                format!("receding {}", d.name),
                "receding".into(),
                config,
                seeds,
            ));
        }
        for (name, mode, config, k) in plan {
            let dir = runs.join(format!("N{n}-{}", name.replace(' ', "-")));
            let cfg = runs.join(format!("N{n}-{}.toml", name.replace(' ', "-")));
            std::fs::write(&cfg, config)?;
            eprintln!("building{n}: {name}, {k} seed(s)");
            let row = run(root, &bin, n, &name, &mode, &cfg, &dir, k)?;
            eprintln!(
                "  J_cl {:.3} +- {:.3}, {:.2} ms per step, {:.0} executions per step, {:.1} MiB",
                row.j_mean, row.j_std, row.step_ms, row.executions_per_step, row.peak_mib
            );
            rows.push(row);
        }
        for design in DESIGNS.iter().map(|d| d.name) {
            let (vjp, mib) = bench(root, &bin, n, design)?;
            eprintln!(
                "  {design}: forward + VJP {:.3} ms, {mib:.1} MiB",
                1e3 * vjp
            );
            let name = format!("receding {design}");
            match rows.iter_mut().find(|r| r.zones == n && r.run == name) {
                Some(r) => (r.vjp_s, r.circuit_mib) = (Some(vjp), Some(mib)),
                None => rows.push(Row {
                    zones: n,
                    run: format!("{name} (not run)"),
                    qubits: n.to_string(),
                    params: 3 * n * 4,
                    j_mean: f64::NAN,
                    j_std: f64::NAN,
                    seeds: 0,
                    failed: 0,
                    step_ms: f64::NAN,
                    executions_per_step: f64::NAN,
                    peak_mib: f64::NAN,
                    wall_s: 0.0,
                    vjp_s: Some(vjp),
                    circuit_mib: Some(mib),
                }),
            }
        }
    }
    write_results(&out, &rows, seeds)?;
    crate::runs::point_latest(&out)?;
    eprintln!(
        "scale: README.md, scale.json, scale.svg in {}",
        out.display()
    );
    if update_docs {
        write_results(&root.join("results/scale"), &rows, seeds)?;
        eprintln!("scale: results/scale/ (tracked) rewritten (--update-docs)");
    }
    Ok(())
}

/// Packages the four building FMUs into `models/` when any is missing.
fn ensure_building_fmus(root: &Path) -> anyhow::Result<()> {
    let missing = fmus::BUILDINGS
        .iter()
        .any(|id| !root.join("models").join(format!("{id}.fmu")).exists());
    if missing {
        eprintln!("packaging the plant FMUs into models/");
        fmus::build(root, &root.join("models")).map_err(|e| anyhow::anyhow!(e))?;
    }
    demo::ensure_fmus(root)
}

/// `text` with the design keys of its `[policy]` table replaced by `lines`.
fn with_policy(text: &str, lines: &str) -> anyhow::Result<String> {
    let mut out = String::new();
    let mut in_policy = false;
    let mut found = false;
    for line in text.lines() {
        let trimmed = line.trim_start();
        if trimmed.starts_with('[') {
            in_policy = trimmed.starts_with("[policy]");
            out.push_str(line);
            out.push('\n');
            if in_policy {
                found = true;
                out.push_str(lines);
            }
            continue;
        }
        let key = trimmed.split('=').next().unwrap_or("").trim();
        if in_policy
            && [
                "design",
                "qubits",
                "layers",
                "entangler",
                "block",
                "halo",
                "shared",
            ]
            .contains(&key)
        {
            continue;
        }
        out.push_str(line);
        out.push('\n');
    }
    anyhow::ensure!(found, "the config has no [policy] table");
    Ok(out)
}

/// Runs one `qimpc-cosim` process and reads its summary.
#[allow(clippy::too_many_arguments)]
fn run(
    root: &Path,
    bin: &Path,
    n: usize,
    name: &str,
    mode: &str,
    config: &Path,
    dir: &Path,
    seeds: usize,
) -> anyhow::Result<Row> {
    let fmu = root.join("models").join(format!("building{n}.fmu"));
    let start = Instant::now();
    let child = Command::new(bin)
        .current_dir(root)
        .env("RAYON_NUM_THREADS", "1")
        .arg("--fmu")
        .arg(&fmu)
        .arg("--config")
        .arg(config)
        .args(["--mode", mode, "--quiet", "--seeds", &seeds.to_string()])
        .arg("--out")
        .arg(dir)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .context("could not start qimpc-cosim")?;
    let (status, peak_kib, stderr) = wait_with_peak(child)?;
    let wall_s = start.elapsed().as_secs_f64();
    if status != 0 {
        bail!("building{n} / {name}: qimpc-cosim exited with {status}:\n{stderr}");
    }
    let path: PathBuf = dir.join("summary.json");
    let text = std::fs::read_to_string(&path)
        .with_context(|| format!("cannot read {}", path.display()))?;
    let s: serde_json::Value =
        serde_json::from_str(&text).with_context(|| format!("{} is not JSON", path.display()))?;
    let per_seed = s["per_seed"]
        .as_array()
        .with_context(|| format!("{}: no per_seed", path.display()))?;
    let steps = s["steps"].as_f64().unwrap_or(1.0).max(1.0);
    let mean = |key: &str| {
        per_seed.iter().filter_map(|r| r[key].as_f64()).sum::<f64>() / per_seed.len().max(1) as f64
    };
    let pol = &s["provenance"]["config"]["policy"];
    let qubits = match (mode, pol["design"].as_str().unwrap_or("qubit-per-state")) {
        ("classical", _) => "-".to_string(),
        (_, "amplitude") => format!("{}", (usize::BITS - (n - 1).leading_zeros()) + 1),
        (_, "blocks") => {
            let q = pol["block"].as_u64().unwrap_or(4) + 2 * pol["halo"].as_u64().unwrap_or(1);
            format!(
                "{} x {q}",
                n.div_ceil(pol["block"].as_u64().unwrap_or(4) as usize)
            )
        }
        _ => pol["qubits"].as_u64().unwrap_or(0).to_string(),
    };
    let params = per_seed
        .first()
        .and_then(|r| r["final_params"].as_array())
        .map_or(0, Vec::len);
    Ok(Row {
        zones: n,
        run: name.into(),
        qubits,
        params,
        j_mean: s["stats"]["j_cl"]["mean"].as_f64().unwrap_or(f64::NAN),
        j_std: s["stats"]["j_cl"]["std"].as_f64().unwrap_or(0.0),
        seeds: per_seed.len(),
        failed: per_seed
            .iter()
            .filter(|r| r["failed"].as_bool() == Some(true))
            .count(),
        step_ms: 1e3 * mean("wall_seconds_per_step"),
        executions_per_step: mean("circuit_executions") / steps,
        peak_mib: peak_kib as f64 / 1024.0,
        wall_s,
        vjp_s: None,
        circuit_mib: None,
    })
}

/// One forward + VJP of `design`'s circuit at building`n`'s start state
/// (`qimpc-cosim circuit --bench`, the fastest batch): seconds, and the
/// peak RSS of the process in MiB.
fn bench(root: &Path, bin: &Path, n: usize, design: &str) -> anyhow::Result<(f64, f64)> {
    let x: Vec<String> = (0..n)
        .map(|i| format!("{}", (17.0 + 2.0 * (i % 4) as f64 - 22.0) / 5.0))
        .collect();
    let mut cmd = Command::new(bin);
    cmd.current_dir(root).env("RAYON_NUM_THREADS", "1").args([
        "circuit",
        "--no-jacobian",
        "--x",
        &x.join(","),
    ]);
    let repeats = match (design, n) {
        ("qubit-per-zone", 24) => 2,
        ("qubit-per-zone", 16) => 20,
        _ => 200,
    };
    cmd.args(["--bench", &repeats.to_string()]);
    match design {
        "qubit-per-zone" => {
            let readout: Vec<String> = (0..n).map(|w| w.to_string()).collect();
            cmd.args([
                "--qubits",
                &n.to_string(),
                "--layers",
                "4",
                "--entangler",
                "chain",
            ])
            .args(["--readout", &readout.join(",")]);
        }
        "amplitude" => {
            cmd.args([
                "--design",
                "amplitude",
                "--layers",
                "6",
                "--entangler",
                "ring",
            ]);
        }
        _ => {
            cmd.args([
                "--design", "blocks", "--block", "4", "--halo", "1", "--layers", "4",
            ]);
        }
    }
    let mut child = cmd
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .context("could not start qimpc-cosim circuit")?;
    let mut stdout = child.stdout.take().context("no stdout pipe")?;
    let reader = std::thread::spawn(move || {
        let mut s = String::new();
        let _ = std::io::Read::read_to_string(&mut stdout, &mut s);
        s
    });
    let (status, peak_kib, stderr) = wait_with_peak(child)?;
    let text = reader.join().unwrap_or_default();
    if status != 0 {
        bail!("building{n} / {design}: qimpc-cosim circuit exited with {status}:\n{stderr}");
    }
    let json: serde_json::Value =
        serde_json::from_str(&text).context("qimpc-cosim circuit printed no JSON")?;
    let t = &json["timing"];
    let total =
        t["forward_s"].as_f64().unwrap_or(f64::NAN) + t["vjp_s"].as_f64().unwrap_or(f64::NAN);
    Ok((total, peak_kib as f64 / 1024.0))
}

/// Waits for `child` with `wait4`: exit status, peak RSS (KiB), stderr.
fn wait_with_peak(mut child: std::process::Child) -> anyhow::Result<(i32, i64, String)> {
    let mut err = child.stderr.take().context("no stderr pipe")?;
    let reader = std::thread::spawn(move || {
        let mut s = String::new();
        let _ = std::io::Read::read_to_string(&mut err, &mut s);
        s
    });
    let pid = child.id() as libc::pid_t;
    let mut status = 0;
    // SAFETY: rusage is plain data, zero-initialised; wait4 fills it.
    let mut usage: libc::rusage = unsafe { std::mem::zeroed() };
    // SAFETY: pid is our own child, not yet waited for; both pointers are valid.
    let r = unsafe { libc::wait4(pid, &mut status, 0, &mut usage) };
    anyhow::ensure!(
        r == pid,
        "wait4 failed: {}",
        std::io::Error::last_os_error()
    );
    let stderr = reader.join().unwrap_or_default();
    let code = if libc::WIFEXITED(status) {
        libc::WEXITSTATUS(status)
    } else {
        128 + libc::WTERMSIG(status)
    };
    Ok((code, usage.ru_maxrss, stderr))
}

/// `v` with `d` decimals, "-" when not measured.
fn num(v: f64, d: usize) -> String {
    if v.is_finite() {
        format!("{v:.d$}")
    } else {
        "-".into()
    }
}

fn classical_of(rows: &[Row], n: usize) -> f64 {
    rows.iter()
        .find(|r| r.zones == n && r.run == "classical")
        .map_or(f64::NAN, |r| r.j_mean)
}

fn write_results(out: &Path, rows: &[Row], seeds: usize) -> anyhow::Result<()> {
    let mut table = String::from(
        "| N | run | qubits | params | J_cl (mean ± std) | / classical | ms per control step | circuit executions per step | peak RSS MiB | circuit forward + VJP ms | circuit peak RSS MiB | seeds (failed) |\n\
         |---|---|---|---|---|---|---|---|---|---|---|---|\n",
    );
    for r in rows {
        let c = classical_of(rows, r.zones);
        let std = if r.seeds > 1 && r.j_std.is_finite() {
            format!(" ± {:.2}", r.j_std)
        } else {
            String::new()
        };
        writeln!(
            table,
            "| {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} ({}) |",
            r.zones,
            r.run,
            r.qubits,
            if r.run == "classical" {
                "-".into()
            } else {
                r.params.to_string()
            },
            num(r.j_mean, 2) + &std,
            num(r.j_mean / c, 3),
            num(r.step_ms, 2),
            num(r.executions_per_step, 0),
            num(r.peak_mib, 1),
            r.vjp_s.map_or("-".into(), |v| num(1e3 * v, 3)),
            r.circuit_mib.map_or("-".into(), |v| num(v, 1)),
            r.seeds,
            r.failed
        )?;
    }
    let settings = format!(
        "\nSettings: models/building<N>.toml (horizon 10, 10 Adam steps per control step after 300 at the \
         first, 200 control steps); receding and online {seeds} seeds, classical 1 (deterministic); \
         seeds one after another on one thread (RAYON_NUM_THREADS=1) on a shared 2-core machine. \
         Designs: qubit-per-zone N qubits, L = 4, chain entangler (N <= {MAX_QUBIT_PER_STATE} only); \
         amplitude ceil(log2 N) + 1 qubits, L = 6, ring; blocks of 4 zones with a halo of 1 (6-qubit \
         circuits), L = 4, ring, per-block parameters. Online uses each TOML's [policy] (qubit-per-zone at N <= 8, blocks at 16 and 24). \
         Rows marked (not run): the closed loop was not run, the circuit alone was (forward + VJP, fastest \
         of its batches, and the peak RSS of that process). Executions count every block circuit \
         and every forward pass.\n"
    );
    print!("{table}{settings}");
    std::fs::write(
        out.join("README.md"),
        format!(
            "# Scale: the building<N> family (`cargo xtask scale`)\n\n{table}{settings}\n![scale](scale.svg)\n"
        ),
    )?;
    let data: Vec<_> = rows
        .iter()
        .map(|r| {
            json!({
                "zones": r.zones, "run": r.run, "qubits": r.qubits, "params": r.params,
                "j_cl_mean": r.j_mean, "j_cl_std": r.j_std, "ratio_to_classical": r.j_mean / classical_of(rows, r.zones),
                "seeds": r.seeds, "failed": r.failed, "ms_per_step": r.step_ms,
                "executions_per_step": r.executions_per_step, "peak_rss_mib": r.peak_mib, "wall_seconds": r.wall_s,
                "circuit_forward_vjp_seconds": r.vjp_s, "circuit_peak_rss_mib": r.circuit_mib,
            })
        })
        .collect();
    std::fs::write(
        out.join("scale.json"),
        serde_json::to_string_pretty(&json!({ "rows": data }))? + "\n",
    )?;
    figure(&out.join("scale.svg"), rows).map_err(|e| anyhow::anyhow!("scale.svg: {e}"))?;
    println!("table in {}", out.join("README.md").display());
    Ok(())
}

/// The plotting style of every figure of the project (shared with the
/// controller's run and report figures: the same file, not a copy).
#[path = "../../controller/src/report/style.rs"]
#[allow(dead_code)]
mod style;

/// One panel of `scale.svg`.
struct ScalePanel {
    /// Caption.
    title: &'static str,
    /// Y axis label, with the unit.
    y: &'static str,
    /// Log-scale y axis.
    log: bool,
    /// The value of a row, given the classical J_cl at its N.
    value: fn(&Row, f64) -> f64,
    /// Series the panel leaves out.
    skip: fn(&str) -> bool,
    /// A reference level, dashed (the classical NMPC's ratio, 1).
    reference: Option<f64>,
}

/// Panel size and legend top of `scale.svg` (px).
const SCALE_PANEL: (u32, u32) = (520, 400);

const SCALE_PANELS: [ScalePanel; 6] = [
    ScalePanel {
        title: "J_cl / classical J_cl (receding)",
        y: "J_cl ratio (1)",
        log: false,
        value: |r, c| r.j_mean / c,
        // online (2.5-4.5x) would flatten the panel; the table has its ratios
        skip: |name| name == "classical" || name == "online",
        reference: Some(1.0),
    },
    ScalePanel {
        title: "time per control step",
        y: "ms (log scale)",
        log: true,
        value: |r, _| r.step_ms,
        skip: |_| false,
        reference: None,
    },
    ScalePanel {
        title: "circuit executions per control step",
        y: "executions (log scale)",
        log: true,
        value: |r, _| r.executions_per_step,
        skip: |name| name == "classical",
        reference: None,
    },
    ScalePanel {
        title: "peak RSS of the run",
        y: "MiB",
        log: false,
        value: |r, _| r.peak_mib,
        skip: |_| false,
        reference: None,
    },
    ScalePanel {
        title: "policy circuit forward + VJP",
        y: "ms (log scale)",
        log: true,
        value: |r, _| r.vjp_s.map_or(f64::NAN, |v| 1e3 * v),
        skip: |name| name == "classical",
        reference: None,
    },
    ScalePanel {
        title: "peak RSS of the circuit alone",
        y: "MiB (log scale)",
        log: true,
        value: |r, _| r.circuit_mib.unwrap_or(f64::NAN),
        skip: |name| name == "classical",
        reference: None,
    },
];

/// Writes `scale.svg` to `path`.
fn figure(path: &Path, rows: &[Row]) -> Result<(), Box<dyn std::error::Error>> {
    std::fs::write(path, scale_svg(rows)?)?;
    Ok(())
}

/// The series of `scale.svg`: one per run name, in order of appearance
/// (a row "not run" belongs to its design's series).
fn series_names(rows: &[Row]) -> Vec<String> {
    let mut names: Vec<String> = Vec::new();
    for r in rows {
        let n = r.run.trim_end_matches(" (not run)").to_string();
        if !names.contains(&n) {
            names.push(n);
        }
    }
    names
}

/// The text of `scale.svg`: the panels of [`SCALE_PANELS`] against N in
/// the style of the run figures, one legend at the right, outside the data.
fn scale_svg(rows: &[Row]) -> Result<String, Box<dyn std::error::Error>> {
    let names = series_names(rows);
    let mut entries: Vec<style::LegendEntry> = names
        .iter()
        .enumerate()
        .map(|(i, n)| style::LegendEntry::new(n.clone(), style::Swatch::LineDot(style::color(i))))
        .collect();
    let dash = style::Swatch::Line(style::TARGET_COLOR, 2, Some(style::TARGET_DASH));
    entries.push(style::LegendEntry::new("classical NMPC (ratio 1)", dash));
    let lw = style::legend_width(&entries);
    let (pw, ph) = SCALE_PANEL;
    let size = (3 * pw + lw, 50 + 2 * ph);
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, size).into_drawing_area();
        root.fill(&WHITE)?;
        let root = root.titled(
            "Scale: the building<N> family, receding QI-MPC per policy design, online and classical NMPC",
            (style::FONT, style::TITLE_PX),
        )?;
        let (grid, legend) = root.split_horizontally(3 * pw);
        for (area, panel) in grid.split_evenly((2, 3)).iter().zip(&SCALE_PANELS) {
            let y_of = |v: f64| match (panel.log, v > 0.0) {
                (false, _) => v,
                (true, true) => v.log10(),
                (true, false) => f64::NAN,
            };
            let pts = |name: &str| -> Vec<(f64, f64)> {
                rows.iter()
                    .filter(|r| r.run.trim_end_matches(" (not run)") == name)
                    .map(|r| {
                        (
                            r.zones as f64,
                            y_of((panel.value)(r, classical_of(rows, r.zones))),
                        )
                    })
                    .filter(|p| style::is_bounded(p.1))
                    .collect()
            };
            let shown: Vec<(usize, Vec<(f64, f64)>)> = names
                .iter()
                .enumerate()
                .filter(|(_, n)| !(panel.skip)(n))
                .map(|(i, n)| (i, pts(n)))
                .collect();
            let (lo, hi) = style::axis_range(
                shown
                    .iter()
                    .flat_map(|(_, p)| p.iter().map(|q| q.1))
                    .chain(panel.reference.map(y_of)),
                0.08,
            );
            let mut chart = style::chart(area, panel.title, 0.0..26.0, lo..hi)?;
            style::mesh(&mut chart, "zones N", panel.y, panel.log)?;
            for (i, p) in &shown {
                let col = style::color(*i);
                chart.draw_series(LineSeries::new(p.clone(), col.stroke_width(2)))?;
                chart.draw_series(p.iter().map(|q| Circle::new(*q, 4, col.filled())))?;
            }
            if let Some(v) = panel.reference.map(y_of) {
                let (d, g) = style::TARGET_DASH;
                chart.draw_series(DashedLineSeries::new(
                    [(0.0, v), (26.0, v)],
                    d,
                    g,
                    style::TARGET_COLOR.stroke_width(2),
                ))?;
            }
        }
        style::draw_legend(&legend, &entries, 60)?;
        root.present()?;
    }
    Ok(svg)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_policy_table_gets_the_design_keys_and_keeps_the_rest() {
        let text = "id = \"b\"\n[policy]\ndesign = \"qubit-per-state\"\nqubits = 3\nlayers = 4\nentangler = \"ring\"\nmap = \"scale\"\n[cost]\nlayers = 9\n";
        let got = with_policy(text, "design = \"amplitude\"\nlayers = 6\n").unwrap();
        assert_eq!(
            got,
            "id = \"b\"\n[policy]\ndesign = \"amplitude\"\nlayers = 6\nmap = \"scale\"\n[cost]\nlayers = 9\n"
        );
        assert!(with_policy("id = 1\n", "x").is_err());
    }

    fn row(zones: usize, run: &str, j: f64, ms: f64) -> Row {
        Row {
            zones,
            run: run.into(),
            qubits: "3".into(),
            params: 36,
            j_mean: j,
            j_std: 0.0,
            seeds: 1,
            failed: 0,
            step_ms: ms,
            executions_per_step: 230.0,
            peak_mib: 12.0,
            wall_s: 1.0,
            vjp_s: Some(1e-4),
            circuit_mib: Some(8.0),
        }
    }

    #[test]
    fn scale_svg_has_the_panels_and_one_legend_outside_the_data() {
        let rows = [
            row(3, "classical", 10.0, 0.5),
            row(3, "receding amplitude", 11.0, 20.0),
            row(8, "classical", 20.0, 0.9),
            row(8, "receding amplitude", 21.0, 60.0),
            row(24, "receding blocks (not run)", f64::NAN, f64::NAN),
        ];
        let svg = scale_svg(&rows).unwrap();
        for text in ["time per control step", "zones N", "ms (log scale)", "MiB"] {
            assert!(svg.contains(text), "{text} missing");
        }
        // Each series once in the legend, at the right of the three panels.
        let grid_w = 3.0 * SCALE_PANEL.0 as f64;
        for name in ["classical", "receding amplitude", "receding blocks"] {
            let tag = format!(">\n{name}\n</text>");
            assert_eq!(svg.matches(&tag).count(), 1, "{name}: {svg}");
            let at = svg.find(&tag).unwrap();
            let open = svg[..at].rfind("<text").unwrap();
            let x: f64 = svg[open..at]
                .split("x=\"")
                .nth(1)
                .and_then(|v| v.split('"').next())
                .and_then(|v| v.parse().ok())
                .unwrap();
            assert!(x > grid_w, "{name} at x = {x}, inside the panels");
        }
    }
}
