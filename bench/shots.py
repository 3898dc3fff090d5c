"""Shots at hardware-realistic cost: exact, parameter-shift and SPSA side by side.

Runs the release binary on the plant FMUs, one configuration after another
in the same process tree, and prints per configuration J_cl (mean +- std
over the seeds), wall time per control step (ms, mean over seeds) with its
ratio to the exact adjoint run of the same plant and mode, and circuit
executions per seed:

- receding on room: exact (adjoint), 1000 shots parameter-shift, 1000 shots
  SPSA (with --directions and --h);
- online on every plant: exact, parameter-shift and SPSA at 1000 shots.

Seeds run one after another (RAYON_NUM_THREADS=1). The time per step is the
process's CPU time (user + system, from getrusage) over all control steps
of all seeds, which a shared machine's load does not inflate; the wall time
per step the binary reports is printed beside it.

    cargo build --release -p qimpc && cargo xtask fmus
    python3 bench/shots.py [--seeds 5] [--shots 1000] [--directions 10] [--h 0.15]
                           [--lr 0.07] [--only receding|online] [--plants room,vehicle]

Needs nothing beyond the Python standard library.
"""

import argparse
import json
import os
import re
import resource
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
BIN = ROOT / "target/release/qimpc-cosim"
PLANTS = ["tracking", "room", "vehicle", "pendulum", "double_pendulum"]


def config_text(plant, mode, gradient, directions, h):
    """The plant's TOML with `gradient` (and SPSA settings) set on the
    policy of `mode` (`[policy]` for receding, `online.policy` for online)."""
    text = (ROOT / f"models/{plant}.toml").read_text()
    if gradient is None:
        return text
    keys = f'gradient = "{gradient}"'
    if gradient == "spsa":
        keys += f", spsa = {{ directions = {directions}, h = {h} }}"
    if mode == "receding":
        new, n = re.subn(r"^\[policy\][^\n]*\n", lambda m: m.group(0) + keys.replace(", spsa", "\nspsa") + "\n", text, count=1, flags=re.M)
    else:
        new, n = re.subn(r"^(policy = \{ )", lambda m: m.group(1) + keys + ", ", text, count=1, flags=re.M)
    if n != 1:
        sys.exit(f"error: models/{plant}.toml: cannot find the {mode} policy to set `gradient`")
    return new


LR = []  # extra flags for every run (--lr)


def run(plant, mode, gradient, shots, seeds, directions, h, tmp):
    name = f"{plant}-{mode}-{gradient or 'adjoint'}-{shots}"
    cfg = Path(tmp) / f"{name}.toml"
    cfg.write_text(config_text(plant, mode, gradient, directions, h))
    out = Path(tmp) / name
    cmd = [str(BIN), "--fmu", str(ROOT / f"models/{plant}.fmu"), "--config", str(cfg),
           "--mode", mode, "--seeds", str(seeds), "--shots", str(shots), "--quiet",
           "--out", str(out)] + LR
    env = dict(os.environ, RAYON_NUM_THREADS="1")
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    p = subprocess.run(cmd, capture_output=True, text=True, env=env)
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if p.returncode != 0:
        sys.exit(f"error: {' '.join(cmd)} exited {p.returncode}:\n{p.stderr}")
    summary = json.loads((out / "summary.json").read_text())
    s = summary["stats"]
    steps = sum(r["steps_completed"] for r in summary["per_seed"])
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return {
        "j_cl": (s["j_cl"]["mean"], s["j_cl"]["std"]),
        "wall_ms": 1e3 * s["wall_seconds_per_step"]["mean"],
        "ms": 1e3 * cpu / steps,
        "executions": s["circuit_executions"]["mean"],
    }


def table(title, rows):
    print(f"\n{title}\n")
    print("| plant | mode | gradient | shots | J_cl (x exact) | CPU ms per step | x exact adjoint | wall ms per step | executions per seed |")
    print("|---|---|---|---|---|---|---|---|---|")
    for plant, mode, label, shots, r, base in rows:
        ratio = r["ms"] / base["ms"]
        j = r["j_cl"]
        jr = j[0] / base["j_cl"][0]
        print(f"| {plant} | {mode} | {label} | {shots} | {j[0]:.4f} ± {j[1]:.4f} ({jr:.3f}x) "
              f"| {r['ms']:.4g} | {ratio:.2f} | {r['wall_ms']:.4g} | {r['executions']:.0f} |")
    sys.stdout.flush()


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--seeds", type=int, default=5)
    ap.add_argument("--shots", type=int, default=1000)
    ap.add_argument("--directions", type=int, default=10, help="SPSA directions per estimate")
    ap.add_argument("--h", type=float, default=0.15, help="SPSA step")
    ap.add_argument("--online-directions", type=int, default=None,
                    help="SPSA directions in online mode (default: --directions)")
    ap.add_argument("--only", choices=["receding", "online"])
    ap.add_argument("--lr", type=float, help="learning rate of every run (default: each config's)")
    ap.add_argument("--plants", default=",".join(PLANTS))
    a = ap.parse_args()
    if not BIN.is_file():
        sys.exit(f"error: {BIN} not found: cargo build --release -p qimpc")
    plants = a.plants.split(",")
    if a.lr is not None:
        LR.extend(["--lr", str(a.lr)])
    for p in plants:
        if not (ROOT / f"models/{p}.fmu").is_file():
            sys.exit(f"error: models/{p}.fmu not found: cargo xtask fmus")
    print(f"seeds 0..{a.seeds - 1}, {a.shots} shots, SPSA h = {a.h}, "
          f"{a.directions} direction(s) (online: {a.online_directions or a.directions}), "
          f"learning rate {a.lr or 'of each config'}")
    with tempfile.TemporaryDirectory() as tmp:
        if a.only in (None, "receding") and "room" in plants:
            base = run("room", "receding", None, 0, a.seeds, a.directions, a.h, tmp)
            rows = [("room", "receding", "adjoint (exact)", 0, base, base)]
            for grad, label in [("parameter-shift", "parameter-shift"), ("spsa", f"SPSA, {a.directions} dir.")]:
                r = run("room", "receding", grad, a.shots, a.seeds, a.directions, a.h, tmp)
                rows.append(("room", "receding", label, a.shots, r, base))
            table("receding on room", rows)
        if a.only in (None, "online"):
            d = a.online_directions or a.directions
            rows = []
            for plant in plants:
                base = run(plant, "online", None, 0, a.seeds, d, a.h, tmp)
                rows.append((plant, "online", "adjoint (exact)", 0, base, base))
                for grad, label in [("parameter-shift", "parameter-shift"), ("spsa", f"SPSA, {d} dir.")]:
                    r = run(plant, "online", grad, a.shots, a.seeds, d, a.h, tmp)
                    rows.append((plant, "online", label, a.shots, r, base))
            table("online on every plant", rows)


if __name__ == "__main__":
    main()
