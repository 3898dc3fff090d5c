"""Time one macro step of a closed loop plant + policy controller in
`qimpc-cosim cosim --scheme jacobi` and in fmpy's SSP simulator
(`fmpy.ssp.simulation.simulate_ssp`) on the same archive, side by side.

    cargo xtask fmus
    cargo build --release -p qimpc --bin qimpc-cosim && cargo build --release -p qimpc_controller
    cp target/fmus/models/room.fmu models/room.toml /tmp/   # the run reads room.toml beside the FMU
    target/release/qimpc-cosim --fmu /tmp/room.fmu --mode online --steps 20 --out /tmp/room-train -q
    target/release/qimpc-cosim export-controller --policy /tmp/room-train/policy.json \
        --plant /tmp/room.fmu -o /tmp/room_qimpc.fmu
    target/release/qimpc-cosim export-system --plant /tmp/room.fmu \
        --controller /tmp/room_qimpc.fmu -o /tmp/room_loop.ssp
    .venv/bin/python bench/cosim_vs_fmpy.py /tmp/room_loop.ssp [/tmp/vehicle_loop.ssp ...] \
        [--steps N] [--ours-steps M] [--repeats R] \
        [--baseline OLD/qimpc-cosim [--baseline-ssp OLD/room_loop.ssp ...]]

Both masters run the same scheme (fmpy's) on the same FMUs, recording
every connector at every step (ours also writes its CSV, to /dev/null).
Each is run for N and for 2N macro steps (N = 10000 for fmpy, 100000 for
qimpc-cosim, whose start-up would otherwise dominate), R times each,
interleaved; the difference of the fastest 2N and the fastest N run,
divided by N, is the time per macro step without the start-up (unpacking,
loading, instantiation), which both pay once. CPU time (user + system, of
the process and of the qimpc-cosim child), not wall time: on a loaded
machine wall times swing by up to 10x. The load average is printed with
the figures.

The controller evaluates its policy only when an input has changed since
the last evaluation (it is the same FMU under both masters): the script
counts the steps at which the controller's inputs changed in our CSV of
N steps. A loop that settles (room) evaluates the policy in its first few
hundred steps only; one that keeps moving (vehicle: the distance s grows)
at every step. `--baseline` times a second qimpc-cosim build (an older
commit) in the same run, for before/after figures on the same load, on
`--baseline-ssp` (one per archive: the controller FMU carries its own
library, so the old controller needs the archive exported by the old
build; default: the same archives).
"""
import argparse
import csv
import os
import resource
import subprocess
import tempfile
import time

from fmpy.ssp.simulation import simulate_ssp

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def fmpy_seconds(ssp, steps, h):
    start = time.process_time()
    simulate_ssp(ssp, stop_time=steps * h, step_size=h)
    return time.process_time() - start


def children_cpu():
    r = resource.getrusage(resource.RUSAGE_CHILDREN)
    return r.ru_utime + r.ru_stime


def cosim(binary, ssp, steps, h, out):
    subprocess.run(
        [binary, "cosim", ssp, "--scheme", "jacobi", "--stop-time", repr(steps * h),
         "--step-size", repr(h), "--max-rows", str(4 * steps + 10), "--output-file", out],
        check=True,
    )


def ours_seconds(binary, ssp, steps, h):
    start = children_cpu()
    cosim(binary, ssp, steps, h, os.devnull)
    return children_cpu() - start


def input_changes(binary, ssp, steps, h):
    """Steps (after the first) at which a `controller.*` input changed."""
    with tempfile.TemporaryDirectory() as tmp:
        out = os.path.join(tmp, "loop.csv")
        cosim(binary, ssp, steps, h, out)
        with open(out, newline="") as f:
            rows = csv.reader(f)
            header = next(rows)
            cols = [i for i, n in enumerate(header) if n.startswith("controller.")]
            changed, last, total = 0, None, 0
            for row in rows:
                now = [row[i] for i in cols]
                if last is not None:
                    total += 1
                    changed += now != last
                last = now
    return changed, total


def load():
    return "load average %.2f %.2f %.2f" % os.getloadavg()


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("ssp", nargs="+")
    parser.add_argument("--steps", type=int, default=10000, help="fmpy's N")
    parser.add_argument("--ours-steps", type=int, default=100000,
                        help="qimpc-cosim's N (more: its start-up dominates short runs)")
    parser.add_argument("--repeats", type=int, default=5, help="runs of each length")
    parser.add_argument("--step-size", type=float, default=0.1)
    parser.add_argument("--cosim", default=os.path.join(ROOT, "target", "release", "qimpc-cosim"))
    parser.add_argument("--baseline", help="a second qimpc-cosim to time side by side")
    parser.add_argument("--baseline-ssp", nargs="+",
                        help="the archives for --baseline, one per SSP (default: the same)")
    a = parser.parse_args()
    h = a.step_size
    old = a.baseline_ssp or a.ssp
    if len(old) != len(a.ssp):
        parser.error(f"--baseline-ssp: {len(old)} archives for {len(a.ssp)} SSPs")
    for ssp, old_ssp in zip(a.ssp, old):
        runs = {"fmpy": (lambda n: fmpy_seconds(ssp, n, h), a.steps),
                "ours": (lambda n: ours_seconds(a.cosim, ssp, n, h), a.ours_steps)}
        if a.baseline:
            runs["baseline"] = (lambda n: ours_seconds(a.baseline, old_ssp, n, h), a.ours_steps)
        print(f"{ssp}: h = {h}, {load()}")
        best = {(k, m): float("inf") for k in runs for m in (1, 2)}
        for _ in range(a.repeats):
            for k, (run, n) in runs.items():
                for m in (1, 2):
                    best[k, m] = min(best[k, m], run(m * n))
        per = {k: (best[k, 2] - best[k, 1]) / n for k, (_, n) in runs.items()}
        changed, total = input_changes(a.cosim, ssp, a.steps, h)
        print(f"  controller inputs changed at {changed} of {total} steps (policy evaluations)")
        print(f"  fmpy simulate_ssp      : {per['fmpy'] * 1e6:9.2f} us per macro step")
        print(f"  qimpc-cosim cosim      : {per['ours'] * 1e6:9.2f} us per macro step")
        if a.baseline:
            print(f"  baseline cosim         : {per['baseline'] * 1e6:9.2f} us per macro step"
                  f"  ({per['baseline'] / per['ours']:.2f}x ours)")
            print(f"  ratio fmpy / baseline  : {per['fmpy'] / per['baseline']:9.1f}x")
        print(f"  ratio fmpy / ours      : {per['fmpy'] / per['ours']:9.1f}x")
        print(f"  ({load()})")


if __name__ == "__main__":
    main()
