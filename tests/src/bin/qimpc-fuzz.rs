//! `qimpc-fuzz`: the fuzzing harness of `qimpc_integration::fuzz` for long
//! local runs (`cargo xtask fuzz --minutes N [--seed S]` builds and runs it).
//!
//! ```text
//! qimpc-fuzz --cosim PATH [--minutes N | --cases N] [--seed S]
//!            [--targets archive,description,config,flags] [--jobs J]
//!            [--timeout-secs T] [--no-extreme-sizes] [--verbose]
//! ```
//! Prints the counts per target and every bad case (kept under
//! `target/fuzz-failures/`); exits 1 when any case panicked, was killed by
//! a signal, timed out, wrote outside its folder or went over 1 GiB.

use std::path::PathBuf;
use std::process::ExitCode;
use std::time::{Duration, Instant};

use qimpc_integration::fuzz::{Budget, Options, Target, run};

fn main() -> ExitCode {
    match parse(std::env::args().skip(1).collect()) {
        Ok(options) => {
            let budget = match options.budget {
                Budget::Cases(n) => format!("{n} cases per target"),
                Budget::Until(t) => format!(
                    "{:.1} minutes",
                    t.saturating_duration_since(Instant::now()).as_secs_f64() / 60.0
                ),
            };
            eprintln!(
                "qimpc-fuzz: seed {}, {budget}, targets {}, {} jobs, timeout {:?}, extreme sizes {}",
                options.seed,
                options
                    .targets
                    .iter()
                    .map(|t| t.name())
                    .collect::<Vec<_>>()
                    .join(","),
                options.jobs,
                options.timeout,
                options.extreme_sizes
            );
            let report = run(&options);
            print!("{}", report.table());
            if report.failed() {
                ExitCode::from(1)
            } else {
                ExitCode::SUCCESS
            }
        }
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::from(2)
        }
    }
}

fn parse(args: Vec<String>) -> Result<Options, String> {
    let root = qimpc_integration::workspace_root();
    let mut options = Options {
        seed: 1,
        budget: Budget::Until(Instant::now() + Duration::from_secs(60)),
        targets: Target::ALL.to_vec(),
        cosim: root.join("target/release/qimpc-cosim"),
        timeout: Duration::from_secs(30),
        extreme_sizes: true,
        jobs: 2,
        failures: root.join("target/fuzz-failures"),
        verbose: false,
        scratch: std::env::temp_dir().join(format!("qimpc-fuzz-{}", std::process::id())),
    };
    let mut it = args.into_iter();
    while let Some(flag) = it.next() {
        let mut value = || it.next().ok_or_else(|| format!("{flag} needs a value"));
        let number = |v: String| {
            v.parse::<f64>()
                .map_err(|_| format!("{flag}: `{v}` is not a number"))
        };
        match flag.as_str() {
            "--cosim" => options.cosim = PathBuf::from(value()?),
            "--minutes" => {
                let m = number(value()?)?;
                if !(m > 0.0 && m < 1e6) {
                    return Err(format!(
                        "--minutes: {m} is not a positive number of minutes"
                    ));
                }
                options.budget = Budget::Until(Instant::now() + Duration::from_secs_f64(m * 60.0));
            }
            "--cases" => {
                let v = value()?;
                options.budget = Budget::Cases(
                    v.parse()
                        .map_err(|_| format!("--cases: `{v}` is not a count"))?,
                );
            }
            "--seed" => {
                let v = value()?;
                options.seed = v
                    .parse()
                    .map_err(|_| format!("--seed: `{v}` is not a number"))?;
            }
            "--jobs" => {
                let v = value()?;
                options.jobs = v
                    .parse()
                    .map_err(|_| format!("--jobs: `{v}` is not a count"))?;
            }
            "--timeout-secs" => {
                let t = number(value()?)?;
                if !(t > 0.0 && t < 1e6) {
                    return Err(format!("--timeout-secs: {t} is not a positive number"));
                }
                options.timeout = Duration::from_secs_f64(t);
            }
            "--targets" => {
                let v = value()?;
                options.targets = v
                    .split(',')
                    .map(|name| {
                        Target::ALL
                            .into_iter()
                            .find(|t| t.name() == name)
                            .ok_or_else(|| format!("--targets: no target `{name}` (archive, description, config, flags, controller, ssp, policy, fmi3)"))
                    })
                    .collect::<Result<_, _>>()?;
            }
            "--no-extreme-sizes" => options.extreme_sizes = false,
            "--verbose" => options.verbose = true,
            other => return Err(format!("unknown flag `{other}`")),
        }
    }
    if !options.cosim.is_file() {
        return Err(format!(
            "{} not found: build it (cargo build --release -p qimpc --bin qimpc-cosim) or pass --cosim",
            options.cosim.display()
        ));
    }
    // The cases run in their own folders.
    options.cosim = options
        .cosim
        .canonicalize()
        .map_err(|e| format!("{}: {e}", options.cosim.display()))?;
    Ok(options)
}
