#!/usr/bin/env python3
"""The Python binding's overhead and the Ray sweep's speed-up.

1. Circuit.vjp from Python (qimpc.Circuit, numpy arrays in and out) at
   n = 10, L = 2 (rxyz encoding of 3 inputs, ring, readouts Z0..Z2), side
   by side with the same call in Rust (`qimpc-cosim circuit --bench`) and
   with lightning.qubit's adjoint gradient called from Python the same
   way (qml.grad of w . <Z> in (x, params)). Fastest of up to 10 batches
   for every entry alike (the machine is shared).

2. A 20-job sweep (`qimpc.sweep(..., backend="ray")`) with Ray on 1 CPU
   and on 2 CPUs (num_cpus=1 / 2: one worker per CPU), the same jobs, the
   same table; wall time of each and the speed-up.

Build everything in release mode first (from the workspace root):

    cargo build --release -p qimpc --bin qimpc-cosim
    (cd python && VIRTUAL_ENV=$PWD/../.venv ../.venv/bin/maturin develop --release)
    .venv/bin/pip install pennylane==0.45.1 pennylane-lightning==0.45.0   # optional: the lightning column
    cargo xtask fmus
    .venv/bin/python bench/python_binding.py [--part circuit|sweep|both]
"""

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent


def timeit(fn, budget, max_reps=200000):
    """Seconds per call: a warm-up, then up to 10 batches filling `budget`
    seconds; the fastest batch counts (as `qimpc-cosim circuit --bench`)."""
    fn()
    t0 = time.perf_counter()
    fn()
    first = time.perf_counter() - t0
    total = int(max(10, min(max_reps, budget / max(first, 1e-9))))
    batches = min(10, total)
    per = max(1, total // batches)
    best = float("inf")
    for _ in range(batches):
        t0 = time.perf_counter()
        for _ in range(per):
            fn()
        best = min(best, (time.perf_counter() - t0) / per)
    return best


def fmt(t):
    if t != t:
        return "-"
    return f"{t * 1e6:.1f} us" if t < 1e-3 else f"{t * 1e3:.2f} ms"


def circuit_part(binary, n, layers, budget):
    import qimpc

    k = min(3, n)
    x = np.array([0.3, -0.2, 0.7][:k])
    p = 0.1 * (np.arange(3 * n * layers) + 1)
    w = np.ones(k)
    c = qimpc.Circuit(n, layers, readout=list(range(k)))
    t_py_vjp = timeit(lambda: c.vjp(x, p, w), budget)
    t_py_fwd = timeit(lambda: c.expval(x, p), budget)
    z_py = c.expval(x, p)

    def rust(reps):
        cmd = [str(binary), "circuit", "--qubits", str(n), "--layers", str(layers),
               "--x", ",".join(repr(float(v)) for v in x),
               "--readout", ",".join(map(str, range(k))),
               "--params", ",".join(repr(float(v)) for v in p),
               "--no-jacobian", "--bench", str(reps)]
        return json.loads(subprocess.run(cmd, check=True, capture_output=True, text=True).stdout)

    probe = rust(10)["timing"]
    reps = int(max(10, min(200000, budget / max(probe["vjp_s"], 1e-9))))
    r = rust(reps)
    assert np.array_equal(np.array(r["expvals"]), z_py), "Rust and Python readouts differ"
    rows = [("qimpc.Circuit from Python", t_py_fwd, t_py_vjp),
            ("qimpc-cosim circuit --bench (Rust)", r["timing"]["forward_s"], r["timing"]["vjp_s"])]
    try:
        import pennylane as qml
        from pennylane import numpy as pnp

        sys.path.insert(0, str(ROOT / "bench"))
        from compare_pennylane import pennylane_circuit

        f = pennylane_circuit(qml, n, layers, "lightning.qubit", "adjoint")
        xa, pa = pnp.array(x, requires_grad=True), pnp.array(p, requires_grad=True)
        cost = lambda x, p: pnp.dot(pnp.array(w), qml.math.stack(f(x, p)))  # noqa: E731
        g = qml.grad(cost, argnums=[0, 1])
        z_l = np.array([float(v) for v in f(x, p)])
        assert np.max(np.abs(z_l - z_py)) < 1e-10, "lightning.qubit's readouts differ"
        rows.append((f"lightning.qubit from Python (pennylane {qml.__version__})",
                     timeit(lambda: f(x, p), budget), timeit(lambda: g(xa, pa), budget)))
    except ImportError:
        rows.append(("lightning.qubit (pennylane not installed)", float("nan"), float("nan")))
    print(f"\nCircuit at n = {n}, L = {layers}: seconds per call (fastest batch)\n")
    print(f"{'':44} {'forward':>12} {'forward+VJP':>12}")
    for name, tf, tv in rows:
        print(f"{name:44} {fmt(tf):>12} {fmt(tv):>12}")
    py, rs = rows[0], rows[1]
    print(f"\nbinding overhead: VJP {py[2] / rs[2]:.2f}x the Rust call "
          f"(+{(py[2] - rs[2]) * 1e6:.1f} us), forward {py[1] / rs[1]:.2f}x "
          f"(+{(py[1] - rs[1]) * 1e6:.1f} us)")
    if rows[2][2] == rows[2][2]:
        print(f"lightning.qubit's gradient from Python / qimpc's VJP from Python: {rows[2][2] / py[2]:.1f}x")
    return dict(n=n, layers=layers, rows=[dict(name=a, forward_s=b, vjp_s=c) for a, b, c in rows])


def sweep_part(models, jobs, steps):
    import ray

    import qimpc

    # 20 jobs: the tracking plant (10 qubits), receding, one seed each,
    # over layers x learning rate.
    layers = [2, 3, 4, 5]
    lrs = [0.02, 0.05, 0.1, 0.15, 0.2]
    grid = qimpc.grid(layers=layers, lr=lrs)[:jobs]
    common = dict(fmu=str(models / "tracking.fmu"), seeds=1, steps=steps, horizon=5,
                  iterations=5, warmup=20)
    times, tables = {}, {}
    for cpus in (1, 2):
        ray.init(num_cpus=cpus, include_dashboard=False, log_to_driver=False)
        try:
            # Start the workers before the clock (one warm-up job each).
            qimpc.sweep(grid[:cpus], backend="ray", progress=False, **{**common, "steps": 1})
            t0 = time.perf_counter()
            tables[cpus] = qimpc.sweep(grid, backend="ray", progress=False, **common)
            times[cpus] = time.perf_counter() - t0
        finally:
            ray.shutdown()
    same = all(np.array_equal(tables[1][k], tables[2][k]) for k in ("j_cl", "final_error"))
    print(f"\n{len(grid)}-job sweep (tracking, receding, {steps} steps, 1 seed each) on Ray:")
    print(f"  1 CPU (1 worker):   {times[1]:.1f} s")
    print(f"  2 CPUs (2 workers): {times[2]:.1f} s")
    print(f"  speed-up {times[1] / times[2]:.2f}x; same table on both: {same}")
    print(f"  per job (1 worker): {times[1] / len(grid):.2f} s")
    return dict(jobs=len(grid), steps=steps, one=times[1], two=times[2],
                speedup=times[1] / times[2], same=same)


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--part", choices=["circuit", "sweep", "both"], default="both")
    ap.add_argument("--qubits", type=int, default=10)
    ap.add_argument("--layers", type=int, default=2)
    ap.add_argument("--budget", type=float, default=1.0, help="seconds of timing per entry")
    ap.add_argument("--binary", default=str(ROOT / "target/release/qimpc-cosim"))
    ap.add_argument("--models", default=str(ROOT / "models"), help="folder with tracking.fmu")
    ap.add_argument("--jobs", type=int, default=20)
    ap.add_argument("--steps", type=int, default=15)
    ap.add_argument("--json", help="also write the results to this file")
    args = ap.parse_args()
    out = {}
    if args.part in ("circuit", "both"):
        if not Path(args.binary).exists():
            sys.exit(f"error: {args.binary} not found: cargo build --release -p qimpc --bin qimpc-cosim")
        out["circuit"] = circuit_part(args.binary, args.qubits, args.layers, args.budget)
    if args.part in ("sweep", "both"):
        models = Path(args.models)
        if not (models / "tracking.fmu").is_file():
            sys.exit(f"error: no {models / 'tracking.fmu'}: cargo xtask fmus (or --models DIR)")
        out["sweep"] = sweep_part(models, args.jobs, args.steps)
    if args.json:
        Path(args.json).write_text(json.dumps(out, indent=1))


if __name__ == "__main__":
    main()
