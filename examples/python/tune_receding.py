"""Ray Tune over the receding mode of one plant: layers, learning rate and
horizon, minimising J_cl (the mean over seeds).

    pip install ./python 'ray[tune]>=2.9'
    cargo xtask fmus
    python examples/python/tune_receding.py [models/room.fmu] [--samples 12]

Each trial is one qimpc.run in a Ray worker (one CPU); the FMU and its
config travel to the trial as bytes, so a cluster (ray.init(address=...))
needs no shared folder.
"""

import argparse
import os
import tempfile
from pathlib import Path

import ray
from ray import tune

import qimpc


def trial(config, files):
    """One trial: the shipped FMU written to a folder of its own, then run."""
    with tempfile.TemporaryDirectory() as work:
        for name, data in files.items():
            Path(work, name).write_bytes(data)
        fmu = Path(work, next(n for n in files if n.endswith(".fmu")))
        run = qimpc.run(
            fmu,
            mode="receding",
            seeds=config["seeds"],
            steps=config["steps"],
            layers=config["layers"],
            lr=config["lr"],
            horizon=config["horizon"],
            out=Path(work, "out"),
            quiet=True,
        )
    return {"j_cl": float(run.summary["stats"]["j_cl"]["mean"])}


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("fmu", nargs="?", default="models/room.fmu")
    ap.add_argument("--samples", type=int, default=12, help="trials")
    ap.add_argument("--steps", type=int, default=40, help="control steps per run")
    ap.add_argument("--seeds", type=int, default=2)
    ap.add_argument("--address", default=None, help="a Ray cluster (default: a local Ray)")
    args = ap.parse_args()
    fmu = Path(args.fmu)
    files = {fmu.name: fmu.read_bytes()}
    beside = fmu.with_suffix(".toml")
    if beside.is_file():
        files[beside.name] = beside.read_bytes()
    ray.init(address=args.address, include_dashboard=False, log_to_driver=False)
    space = {
        "layers": tune.choice([2, 3, 4]),
        "lr": tune.loguniform(0.02, 0.2),
        "horizon": tune.choice([5, 10, 15]),
        "steps": args.steps,
        "seeds": args.seeds,
    }
    tuner = tune.Tuner(
        tune.with_resources(tune.with_parameters(trial, files=files), {"cpu": 1}),
        param_space=space,
        tune_config=tune.TuneConfig(metric="j_cl", mode="min", num_samples=args.samples),
        run_config=tune.RunConfig(
            storage_path=os.path.abspath("results/tune"), name=fmu.stem, verbose=1
        ),
    )
    results = tuner.fit()
    best = results.get_best_result()
    print(f"best J_cl {best.metrics['j_cl']:.4f} with", {k: best.config[k] for k in ("layers", "lr", "horizon")})
    print(results.get_dataframe()[["config/layers", "config/lr", "config/horizon", "j_cl"]].sort_values("j_cl"))


if __name__ == "__main__":
    main()
