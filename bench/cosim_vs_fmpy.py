"""Time one macro step of the closed loop room + policy controller in
`qimpc-cosim cosim --scheme jacobi` and in fmpy's SSP simulator
(`fmpy.ssp.simulation.simulate_ssp`) on the same archive, side by side.

    cargo xtask fmus
    cargo build --release -p qimpc --bin qimpc-cosim -p qimpc_controller
    target/release/qimpc-cosim --fmu models/room.fmu --mode online --steps 20 --out /tmp/room-train -q
    target/release/qimpc-cosim export-controller --policy /tmp/room-train/policy.json \
        --plant models/room.fmu -o /tmp/room_qimpc.fmu
    target/release/qimpc-cosim export-system --plant models/room.fmu \
        --controller /tmp/room_qimpc.fmu -o /tmp/room_loop.ssp
    .venv/bin/python bench/cosim_vs_fmpy.py /tmp/room_loop.ssp [--steps N] [--ours-steps M]

Both masters run the same scheme (fmpy's) on the same FMUs, recording
every connector at every step (ours writes its CSV to /dev/null). Each is
run for N and for 2N macro steps (N = 2000 for fmpy, 100000 for
qimpc-cosim, whose start-up would otherwise dominate); the difference
divided by N is the time per macro step, without the start-up (unpacking,
loading, instantiation), which both pay once. CPU time (user + system, of
the process and of the qimpc-cosim child), not wall time: on a loaded
machine wall times swing by up to 10x. Best of 3 for each.
"""
import argparse
import os
import resource
import subprocess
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


def ours_seconds(cosim, ssp, steps, h):
    start = children_cpu()
    subprocess.run(
        [cosim, "cosim", ssp, "--scheme", "jacobi", "--stop-time", repr(steps * h),
         "--step-size", repr(h), "--output-file", os.devnull],
        check=True,
    )
    return children_cpu() - start


def per_step(run, steps):
    short = min(run(steps) for _ in range(3))
    long = min(run(2 * steps) for _ in range(3))
    return (long - short) / steps


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("ssp")
    parser.add_argument("--steps", type=int, default=2000, help="fmpy's N")
    parser.add_argument("--ours-steps", type=int, default=100000,
                        help="qimpc-cosim's N (more: its start-up dominates short runs)")
    parser.add_argument("--step-size", type=float, default=0.1)
    parser.add_argument("--cosim", default=os.path.join(ROOT, "target", "release", "qimpc-cosim"))
    a = parser.parse_args()
    h = a.step_size
    theirs = per_step(lambda n: fmpy_seconds(a.ssp, n, h), a.steps)
    ours = per_step(lambda n: ours_seconds(a.cosim, a.ssp, n, h), a.ours_steps)
    print(f"fmpy simulate_ssp : {theirs * 1e6:9.2f} us per macro step")
    print(f"qimpc-cosim cosim : {ours * 1e6:9.2f} us per macro step")
    print(f"ratio             : {theirs / ours:9.1f}x")


if __name__ == "__main__":
    main()
