//! `qimpc-cosim circuit`: evaluate (or draw) one variational circuit.

use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Instant;

use anyhow::{Context, bail};
use qimpc::circuit::{Circuit, CircuitSpec, Encoding, Entangler, GradientMethod};
use qimpc::sim::sample::ShotRng;
use rand::SeedableRng;
use serde::Deserialize;
use serde_json::json;

const AFTER_HELP: &str = "\
Prints the readouts <Z_w>, d<Z_w>/dparams_j (jacobian_params[w][j]) and
d<Z_w>/dx_i (jacobian_x[w][i]) as JSON. With --case, the case's x and params
are used unless given, and `max_abs_diff_from_case` compares with the values
the case records.

Examples:
  qimpc-cosim circuit --qubits 2 --encoding hadamard-ry --x 1,0 --readout 0 --draw
  qimpc-cosim circuit --qubits 10 --x 0.3,-0.2,0.7 --readout 0,1,2
  qimpc-cosim circuit --case tests/data/golden/circuits.json --id n4_L2_rxyz_ring
  qimpc-cosim circuit --qubits 4 --x 0.1 --gradient parameter-shift --epsilon 0.05 --delta 0.05
  qimpc-cosim circuit --design amplitude --x 0.1,-0.2,0.3,0.4,-0.5,0.6,0.7,-0.8 --draw
  qimpc-cosim circuit --design blocks --block 4 --halo 1 --x 0.1,-0.2,0.3,0.4,-0.5,0.6,0.7,-0.8 --draw

With --design amplitude or blocks, x holds one value per zone, every zone is
read out, and the JSON gives the readouts and their adjoint Jacobians.";

/// Flags of `circuit`.
///
/// Evaluates the circuit of docs/algorithm.md section 1 at the normalised input
/// x and the parameters, and prints the readouts <Z_w> and the Jacobians
/// d<Z_w>/dparams_j and d<Z_w>/dx_i as JSON. The circuit comes from flags or
/// from a JSON case in the format of tests/data/golden/circuits.json (then
/// the case's x and params are used unless given, and the output also
/// reports the largest difference from the case's recorded values).
///
/// Examples:
///   qimpc-cosim circuit --qubits 2 --encoding hadamard-ry --x 1,0 --readout 0 --draw
///   qimpc-cosim circuit --case tests/data/golden/circuits.json --id n4_L2_rxyz_ring
#[derive(Debug, clap::Args)]
#[command(after_help = AFTER_HELP)]
pub struct Args {
    #[command(flatten)]
    flags: Box<Flags>,
}

/// The flags themselves (boxed: the subcommand enum stays small).
#[derive(Debug, clap::Args)]
struct Flags {
    /// A JSON circuit case (one case object, or a file with `cases` and --id).
    #[arg(long, value_name = "FILE")]
    case: Option<PathBuf>,
    /// The case to take from a file with several (`cases[].id`).
    #[arg(long)]
    id: Option<String>,
    /// Number of qubits n.
    #[arg(long, value_name = "N")]
    qubits: Option<usize>,
    /// Number of layers L.
    #[arg(long, value_name = "L", default_value_t = 2)]
    layers: usize,
    /// Encoding of x.
    #[arg(long, value_enum, default_value = "rxyz")]
    encoding: EncodingArg,
    /// Entangler after each layer.
    #[arg(long, value_enum, default_value = "ring")]
    entangler: EntanglerArg,
    /// Repeat the encoding before every layer after the first.
    #[arg(long)]
    reupload: bool,
    /// Readout qubits, comma separated (default 0).
    #[arg(long, value_delimiter = ',', value_name = "W,...")]
    readout: Vec<usize>,
    /// The normalised input xh, comma separated, encoded on qubits 0..len-1.
    #[arg(
        long,
        value_delimiter = ',',
        allow_hyphen_values = true,
        value_name = "X,..."
    )]
    x: Option<Vec<f64>>,
    /// The 3nL parameters, comma separated, j = 3(l n + q) + k
    /// (default: theta_j = 0.1 (j + 1), the golden files' choice).
    #[arg(
        long,
        value_delimiter = ',',
        allow_hyphen_values = true,
        value_name = "P,..."
    )]
    params: Option<Vec<f64>>,
    /// Gradient method of the Jacobians.
    #[arg(long, value_enum, default_value = "adjoint")]
    gradient: GradientArg,
    /// Shots per execution (0 = exact); needs --gradient parameter-shift.
    #[arg(long, default_value_t = 0, conflicts_with = "epsilon")]
    shots: u64,
    /// Accuracy of sampled readouts: shots from Hoeffding's bound
    /// M >= 2 ln(2/delta)/eps^2 (with --delta).
    #[arg(long, requires = "delta")]
    epsilon: Option<f64>,
    /// Failure probability for --epsilon.
    #[arg(long, requires = "epsilon")]
    delta: Option<f64>,
    /// Seed of the shot generator.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Print the circuit as text instead of JSON, laid out as PennyLane's
    /// qml.draw does and wrapped like it at 100 columns.
    #[arg(long)]
    draw: bool,
    /// Decimals of the angles in the drawing (0 to 17: an f64 has no more
    /// significant digits).
    #[arg(long, default_value_t = 2, value_parser = clap::value_parser!(u8).range(0..=17))]
    decimals: u8,
    /// The policy design: `amplitude` (the zones of --x as amplitudes on
    /// ceil(log2 N) + 1 qubits) or `blocks` (blocks of --block zones with
    /// --halo neighbours per side); --qubits and --readout are then not used.
    #[arg(long, value_enum, default_value = "qubit-per-state")]
    design: DesignArg,
    /// `--design blocks`: zones per block.
    #[arg(long, default_value_t = 4)]
    block: usize,
    /// `--design blocks`: neighbour zones encoded on either side.
    #[arg(long, default_value_t = 1)]
    halo: usize,
    /// `--design blocks`: one parameter set for every block.
    #[arg(long)]
    shared: bool,
    /// Skip the Jacobians (readouts only).
    #[arg(long)]
    no_jacobian: bool,
    /// Batch timing: run forward, VJP (cotangent all ones) and Jacobian K
    /// times each, in 10 batches, and add the seconds per call of the
    /// fastest and of the median batch under "timing" (wall clock; the
    /// `*_cpu_s` entries: CPU seconds of the fastest batch).
    #[arg(long, value_name = "K")]
    bench: Option<usize>,
}

#[derive(Debug, Clone, Copy, clap::ValueEnum)]
enum EncodingArg {
    Rxyz,
    HadamardRy,
    Ry,
}

#[derive(Debug, Clone, Copy, clap::ValueEnum)]
enum EntanglerArg {
    Ring,
    Chain,
    None,
}

#[derive(Debug, Clone, Copy, PartialEq, clap::ValueEnum)]
enum DesignArg {
    QubitPerState,
    Amplitude,
    Blocks,
}

#[derive(Debug, Clone, Copy, clap::ValueEnum)]
enum GradientArg {
    Adjoint,
    ParameterShift,
    FiniteDifference,
}

/// One case of circuits.json (results optional).
#[derive(Debug, Deserialize)]
struct CaseFile {
    id: Option<String>,
    n_qubits: usize,
    layers: usize,
    #[serde(default)]
    encoding: Encoding,
    #[serde(default)]
    entangler: Entangler,
    #[serde(default)]
    reupload: bool,
    x: Vec<f64>,
    readout_qubits: Vec<usize>,
    params: Option<Vec<f64>>,
    expvals: Option<Vec<f64>>,
    jacobian_params: Option<Vec<Vec<f64>>>,
    jacobian_x: Option<Vec<Vec<f64>>>,
}

/// The largest `--case` file read (16 MiB, as a policy file; the golden
/// cases take 64 KiB).
const MAX_CASE_BYTES: u64 = qimpc::policy_file::MAX_POLICY_BYTES;

fn load_case(path: &Path, id: Option<&str>) -> anyhow::Result<CaseFile> {
    let text = fmu::limits::read_to_string_limited(path, MAX_CASE_BYTES)
        .with_context(|| format!("--case: cannot read {}", path.display()))?;
    let mut value: serde_json::Value =
        serde_json::from_str(&text).with_context(|| format!("{} is not JSON", path.display()))?;
    if let Some(cases) = value.get_mut("cases") {
        let cases: Vec<CaseFile> = serde_json::from_value(cases.take())
            .with_context(|| format!("{}: bad `cases`", path.display()))?;
        let ids: Vec<String> = cases.iter().filter_map(|c| c.id.clone()).collect();
        let Some(id) = id else {
            bail!(
                "{} has {} cases: pick one with --id ({})",
                path.display(),
                cases.len(),
                ids.join(", ")
            );
        };
        return cases
            .into_iter()
            .find(|c| c.id.as_deref() == Some(id))
            .with_context(|| {
                format!(
                    "no case `{id}` in {} (cases: {})",
                    path.display(),
                    ids.join(", ")
                )
            });
    }
    serde_json::from_value(value).with_context(|| format!("{}: not a circuit case", path.display()))
}

fn max_diff(a: &[Vec<f64>], b: &[Vec<f64>]) -> f64 {
    a.iter()
        .flatten()
        .zip(b.iter().flatten())
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max)
}

/// Seconds per call of `f` over `k` calls in up to 10 batches: the fastest
/// batch (robust to other processes on the machine) and the median one.
/// CPU seconds of this process (all its threads).
fn cpu_seconds() -> f64 {
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: clock_gettime writes one timespec into `ts`, a valid pointer.
    unsafe { libc::clock_gettime(libc::CLOCK_PROCESS_CPUTIME_ID, &mut ts) };
    ts.tv_sec as f64 + ts.tv_nsec as f64 * 1e-9
}

/// (fastest, median) wall seconds per call, and the fastest batch's CPU
/// seconds per call (robust to other processes on a loaded machine).
fn time_batches(
    k: usize,
    f: &mut dyn FnMut() -> Result<(), qimpc::circuit::CircuitError>,
) -> anyhow::Result<(f64, f64, f64)> {
    let batches = k.min(10);
    let per = k.div_ceil(batches);
    let mut times = Vec::with_capacity(batches);
    let mut cpu = f64::INFINITY;
    for _ in 0..batches {
        let (t, c) = (Instant::now(), cpu_seconds());
        for _ in 0..per {
            f()?;
        }
        cpu = cpu.min((cpu_seconds() - c) / per as f64);
        times.push(t.elapsed().as_secs_f64() / per as f64);
    }
    times.sort_by(f64::total_cmp);
    Ok((times[0], times[times.len() / 2], cpu))
}

/// A scalable design (`--design amplitude|blocks`) through the VQC policy:
/// the scale map onto [-1, 1] makes the controls the readouts themselves.
fn run_design(args: &Flags) -> anyhow::Result<ExitCode> {
    use qimpc::policy::Policy;
    use qimpc::vqc::{Design, VqcConfig, VqcPolicy};
    if args.case.is_some() {
        bail!("--case describes a qubit-per-state circuit: leave out --design");
    }
    let Some(x) = args.x.clone().filter(|x| !x.is_empty()) else {
        bail!("--design needs --x with one normalised value per zone");
    };
    let k = x.len();
    let mut cfg = VqcConfig::new(1, (0..k).collect(), vec![-1.0; k], vec![1.0; k]);
    cfg.design = match args.design {
        DesignArg::Amplitude => Design::Amplitude,
        _ => Design::Blocks,
    };
    cfg.layers = args.layers;
    cfg.encoding = match args.encoding {
        EncodingArg::Rxyz => Encoding::Rxyz,
        EncodingArg::HadamardRy => Encoding::HadamardRy,
        EncodingArg::Ry => Encoding::Ry,
    };
    cfg.entangler = match args.entangler {
        EntanglerArg::Ring => Entangler::Ring,
        EntanglerArg::Chain => Entangler::Chain,
        EntanglerArg::None => Entangler::None,
    };
    (cfg.block, cfg.halo, cfg.shared) = (args.block, args.halo, args.shared);
    let mut policy = VqcPolicy::new(cfg.clone())?;
    let params = match args.params.clone() {
        Some(p) => p,
        None => (0..policy.n_params())
            .map(|j| 0.1 * (j + 1) as f64)
            .collect(),
    };
    if args.draw {
        print!(
            "{}",
            policy.draw(&x, &params, Some(usize::from(args.decimals)))?
        );
        return Ok(ExitCode::SUCCESS);
    }
    let mut out = json!({
        "design": cfg.design, "block": cfg.block, "halo": cfg.halo, "shared": cfg.shared,
        "layers": cfg.layers, "x": x, "params": params, "gradient": "adjoint",
    });
    if args.no_jacobian {
        out["expvals"] = json!(policy.try_act(&x, &params)?);
    } else {
        let jac = policy.try_jacobian(&x, &params)?;
        out["expvals"] = json!(jac.u);
        out["jacobian_params"] = json!(jac.du_dtheta);
        out["jacobian_x"] = json!(jac.du_dx);
    }
    if let Some(k) = args.bench {
        let k = k.max(1);
        let w = vec![1.0; x.len()];
        let mut forward = || policy.try_act(&x, &params).map(|_| ()).map_err(to_circuit);
        let (fwd_min, fwd_med, fwd_cpu) = time_batches(k, &mut forward)?;
        let mut vjp = || {
            policy
                .try_vjp(&x, &params, &w)
                .map(|_| ())
                .map_err(to_circuit)
        };
        let (vjp_min, vjp_med, vjp_cpu) = time_batches(k, &mut vjp)?;
        out["timing"] = json!({
            "repeats": k,
            "forward_s": fwd_min, "forward_median_s": fwd_med, "forward_cpu_s": fwd_cpu,
            "vjp_s": vjp_min, "vjp_median_s": vjp_med, "vjp_cpu_s": vjp_cpu,
        });
    }
    println!("{}", serde_json::to_string_pretty(&out)?);
    Ok(ExitCode::SUCCESS)
}

/// A policy error as the circuit error [`time_batches`] passes on.
fn to_circuit(e: qimpc::vqc::VqcError) -> qimpc::circuit::CircuitError {
    match e {
        qimpc::vqc::VqcError::Circuit(c) => c,
        e => qimpc::circuit::CircuitError::Invalid {
            field: "policy",
            reason: e.to_string(),
        },
    }
}

/// Runs `circuit`.
pub fn run(args: Args) -> anyhow::Result<ExitCode> {
    let args = *args.flags;
    if args.design != DesignArg::QubitPerState {
        return run_design(&args);
    }
    let case = match &args.case {
        Some(p) => Some(load_case(p, args.id.as_deref())?),
        None => None,
    };
    let (spec, x, case_params) = match &case {
        Some(c) => {
            let x = args.x.clone().unwrap_or_else(|| c.x.clone());
            let spec = CircuitSpec {
                n_qubits: c.n_qubits,
                layers: c.layers,
                encoding: c.encoding,
                entangler: c.entangler,
                reupload: c.reupload,
                n_inputs: x.len(),
                readout_qubits: c.readout_qubits.clone(),
            };
            (spec, x, c.params.clone())
        }
        None => {
            let Some(n) = args.qubits else {
                bail!(
                    "give the circuit with --qubits N (and --layers, --encoding, ...) or --case FILE"
                );
            };
            let x = args.x.clone().unwrap_or_default();
            let spec = CircuitSpec {
                n_qubits: n,
                layers: args.layers,
                encoding: match args.encoding {
                    EncodingArg::Rxyz => Encoding::Rxyz,
                    EncodingArg::HadamardRy => Encoding::HadamardRy,
                    EncodingArg::Ry => Encoding::Ry,
                },
                entangler: match args.entangler {
                    EntanglerArg::Ring => Entangler::Ring,
                    EntanglerArg::Chain => Entangler::Chain,
                    EntanglerArg::None => Entangler::None,
                },
                reupload: args.reupload,
                n_inputs: x.len(),
                readout_qubits: if args.readout.is_empty() {
                    vec![0]
                } else {
                    args.readout.clone()
                },
            };
            (spec, x, None)
        }
    };
    let circuit = Circuit::new(&spec)?;
    let params = match args.params.clone().or(case_params) {
        Some(p) => p,
        None => (0..circuit.n_params())
            .map(|j| 0.1 * (j + 1) as f64)
            .collect(),
    };
    if args.draw {
        print!(
            "{}",
            circuit.draw(&x, &params, Some(usize::from(args.decimals)))?
        );
        return Ok(ExitCode::SUCCESS);
    }
    let shots = match (args.epsilon, args.delta) {
        (Some(e), Some(d)) => qimpc::shots::hoeffding_shots(e, d)?,
        _ => args.shots,
    };
    let method = match args.gradient {
        GradientArg::Adjoint => GradientMethod::Adjoint,
        GradientArg::ParameterShift => GradientMethod::ParameterShift,
        GradientArg::FiniteDifference => GradientMethod::FiniteDifference,
    };
    let mut ws = circuit.workspace()?;
    let mut rng = ShotRng::seed_from_u64(args.seed);
    let mut out = json!({
        "circuit": spec,
        "x": x,
        "params": params,
        "gradient": method,
        "shots": shots,
    });
    if args.no_jacobian {
        let mut z = vec![0.0; circuit.n_readouts()];
        circuit.expvals_sampled(&mut ws, &x, &params, shots, &mut rng, &mut z)?;
        out["expvals"] = json!(z);
    } else {
        let jac = circuit.jacobian(&mut ws, method, &x, &params, shots, &mut rng)?;
        if let Some(c) = &case {
            let mut diff = json!({});
            if let Some(e) = &c.expvals {
                diff["expvals"] = json!(max_diff(
                    std::slice::from_ref(&jac.expvals),
                    std::slice::from_ref(e),
                ));
            }
            if let Some(e) = &c.jacobian_params {
                diff["jacobian_params"] = json!(max_diff(&jac.d_params, e));
            }
            if let Some(e) = &c.jacobian_x {
                diff["jacobian_x"] = json!(max_diff(&jac.d_x, e));
            }
            out["max_abs_diff_from_case"] = diff;
        }
        out["expvals"] = json!(jac.expvals);
        out["jacobian_params"] = json!(jac.d_params);
        out["jacobian_x"] = json!(jac.d_x);
        out["executions_per_gradient"] = json!(method.executions(&circuit));
    }
    if let Some(k) = args.bench {
        let k = k.max(1);
        let m = circuit.n_readouts();
        let (mut z, cot) = (vec![0.0; m], vec![1.0; m]);
        let (mut dp, mut dx) = (vec![0.0; circuit.n_params()], vec![0.0; circuit.n_inputs()]);
        let mut forward = || circuit.expvals(&mut ws, &x, &params, &mut z).map(|_| ());
        let (fwd_min, fwd_med, fwd_cpu) = time_batches(k, &mut forward)?;
        let mut z = vec![0.0; m];
        let mut vjp = || {
            circuit.vjp_with(
                &mut ws, method, &x, &params, &cot, shots, &mut rng, &mut z, &mut dp, &mut dx,
            )
        };
        let (vjp_min, vjp_med, vjp_cpu) = time_batches(k, &mut vjp)?;
        let mut timing = json!({
            "repeats": k,
            "forward_s": fwd_min, "forward_median_s": fwd_med, "forward_cpu_s": fwd_cpu,
            "vjp_s": vjp_min, "vjp_median_s": vjp_med, "vjp_cpu_s": vjp_cpu,
        });
        if !args.no_jacobian {
            let mut jac = || {
                circuit
                    .jacobian(&mut ws, method, &x, &params, shots, &mut rng)
                    .map(|_| ())
            };
            let (jac_min, jac_med, _) = time_batches(k, &mut jac)?;
            timing["jacobian_s"] = json!(jac_min);
            timing["jacobian_median_s"] = json!(jac_med);
        }
        out["timing"] = timing;
    }
    println!("{}", serde_json::to_string_pretty(&out)?);
    Ok(ExitCode::SUCCESS)
}
