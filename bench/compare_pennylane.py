#!/usr/bin/env python3
"""Time the paper's circuit in qimpc and in PennyLane / qulacs, side by side.

The circuit is the one of docs/algorithm.md section 1 as the golden files
use it: rxyz encoding of k = min(3, n) inputs, L layers of Rot on every
qubit, ring of CNOTs, readouts <Z_0..Z_{k-1}>. For each n it times

  ours        `qimpc-cosim circuit --bench K`: forward, and forward + adjoint
              VJP (gradient of w . <Z> in params and inputs, one backward sweep)
  lightning   lightning.qubit, diff_method="adjoint": a QNode call (plain
              arrays), and qml.grad of w . <Z> in (x, params) -- the Python
              call included, which is what a user of the paper's stack pays
  default     default.qubit (backprop): a QNode call and qml.grad
  qulacs      ParametricQuantumCircuit: update_quantum_state + expectations,
              and circuit.backprop(w . Z) (gradient in the circuit's angles)

and prints a table of seconds per call (fastest of up to 10 batches, for
every library alike) and the ratios against ours. It also
checks that every simulator gives the same readouts (column `agree`).

It installs nothing. Make a venv once (see bench/README.md):

  python3 -m venv bench/.venv
  bench/.venv/bin/pip install pennylane==0.45.1 pennylane-lightning==0.45.0 qulacs

then build ours and run:

  cargo build --release -p qimpc --bin qimpc-cosim
  bench/.venv/bin/python bench/compare_pennylane.py [--sizes 2,4,6,10,14,20] [--layers 2]

Single thread: OMP_NUM_THREADS=1 is set for every library.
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


def timeit(fn, budget, max_reps=2000):
    """Seconds per call: one warm-up call, then up to 10 batches filling
    `budget` seconds; the fastest batch counts (robust to other processes on
    a shared machine, and the same rule `qimpc-cosim circuit --bench` uses)."""
    fn()
    t0 = time.perf_counter()
    fn()
    first = time.perf_counter() - t0
    total = int(max(1, min(max_reps, budget / max(first, 1e-9))))
    batches = min(10, total)
    per = max(1, total // batches)
    best = first
    for _ in range(batches):
        t0 = time.perf_counter()
        for _ in range(per):
            fn()
        best = min(best, (time.perf_counter() - t0) / per)
    return best


def inputs(n, layers):
    k = min(3, n)
    x = np.array([0.3, -0.2, 0.7][:k])
    p = 0.1 * (np.arange(3 * n * layers) + 1)
    w = np.ones(k)
    return k, x, p, w


def ours(binary, n, layers, budget):
    k, x, p, w = inputs(n, layers)
    # estimate the cost of one call, then size the batch to the budget
    def run(reps):
        cmd = [
            str(binary), "circuit", "--qubits", str(n), "--layers", str(layers),
            "--encoding", "rxyz", "--entangler", "ring",
            "--x", ",".join(repr(float(v)) for v in x), "--readout", ",".join(map(str, range(k))),
            "--params", ",".join(repr(float(v)) for v in p), "--no-jacobian", "--bench", str(reps),
        ]
        out = subprocess.run(cmd, check=True, capture_output=True, text=True).stdout
        return json.loads(out)

    probe = run(1)["timing"]
    reps = int(max(3, min(20000, budget / max(probe["vjp_s"], 1e-9))))
    res = run(reps)
    return res["expvals"], res["timing"]["forward_s"], res["timing"]["vjp_s"]


def pennylane_circuit(qml, n, layers, device, diff_method):
    dev = qml.device(device, wires=n)
    k = min(3, n)

    @qml.qnode(dev, diff_method=diff_method)
    def f(x, p):
        for i in range(k):
            qml.RY(np.pi * x[i], wires=i)
            qml.RX(np.pi * (x[i] + 0.5), wires=i)
            qml.RZ(np.pi * x[i] / 2, wires=i)
        for l in range(layers):
            for q in range(n):
                j = 3 * (l * n + q)
                qml.Rot(p[j], p[j + 1], p[j + 2], wires=q)
            if n == 2:
                qml.CNOT(wires=[0, 1])
            elif n > 2:
                for q in range(n - 1):
                    qml.CNOT(wires=[q, q + 1])
                qml.CNOT(wires=[n - 1, 0])
        return [qml.expval(qml.PauliZ(w)) for w in range(k)]

    return f


def pennylane(qml, pnp, n, layers, device, diff_method, budget, grad=True):
    k, x, p, w = inputs(n, layers)
    f = pennylane_circuit(qml, n, layers, device, diff_method)
    xa = pnp.array(x, requires_grad=True)
    pa = pnp.array(p, requires_grad=True)
    cost = lambda x, p: pnp.dot(pnp.array(w), qml.math.stack(f(x, p)))  # noqa: E731
    g = qml.grad(cost, argnums=[0, 1])
    # the forward with plain arrays: with trainable ones, lightning's adjoint
    # computes the Jacobian during the forward pass (grad_on_execution)
    z = [float(v) for v in f(x, p)]
    tf = timeit(lambda: f(x, p), budget)
    tg = timeit(lambda: g(xa, pa), budget) if grad else float("nan")
    return z, tf, tg


def qulacs_times(n, layers, budget):
    import qulacs
    from qulacs import Observable, ParametricQuantumCircuit, QuantumState

    k, x, p, w = inputs(n, layers)
    c = ParametricQuantumCircuit(n)
    # qulacs rotations are exp(+i a P/2): negate PennyLane's angles
    for i in range(k):
        c.add_parametric_RY_gate(i, -np.pi * x[i])
        c.add_parametric_RX_gate(i, -np.pi * (x[i] + 0.5))
        c.add_parametric_RZ_gate(i, -np.pi * x[i] / 2)
    for l in range(layers):
        for q in range(n):
            j = 3 * (l * n + q)
            c.add_parametric_RZ_gate(q, -p[j])
            c.add_parametric_RY_gate(q, -p[j + 1])
            c.add_parametric_RZ_gate(q, -p[j + 2])
        if n == 2:
            c.add_CNOT_gate(0, 1)
        elif n > 2:
            for q in range(n - 1):
                c.add_CNOT_gate(q, q + 1)
            c.add_CNOT_gate(n - 1, 0)
    angles = [c.get_parameter(i) for i in range(c.get_parameter_count())]
    obs = [Observable(n) for _ in range(k)]
    for wi, o in enumerate(obs):
        o.add_operator(1.0, f"Z {wi}")
    total = Observable(n)
    for wi in range(k):
        total.add_operator(float(w[wi]), f"Z {wi}")
    state = QuantumState(n)

    def forward():
        for i, a in enumerate(angles):
            c.set_parameter(i, a)
        state.set_zero_state()
        c.update_quantum_state(state)
        return [o.get_expectation_value(state) for o in obs]

    z = [float(np.real(v)) for v in forward()]
    tf = timeit(forward, budget)
    tg = timeit(lambda: c.backprop(total), budget) if hasattr(c, "backprop") else float("nan")
    return z, tf, tg, getattr(qulacs, "__version__", "?")


def fmt(t):
    if t != t:  # nan
        return "-"
    if t < 1e-3:
        return f"{t * 1e6:.1f}us"
    if t < 1:
        return f"{t * 1e3:.2f}ms"
    return f"{t:.2f}s"


def ratio(a, b):
    return "-" if a != a or b != b else f"{a / b:.0f}x" if a / b >= 10 else f"{a / b:.2f}x"


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--sizes", default="2,4,6,10,14,20", help="qubit counts (comma separated)")
    ap.add_argument("--layers", type=int, default=2, help="layers L")
    ap.add_argument("--budget", type=float, default=0.5, help="seconds of timing per entry")
    ap.add_argument("--binary", default=str(ROOT / "target/release/qimpc-cosim"), help="qimpc-cosim to time")
    ap.add_argument("--default-qubit-max", type=int, default=14, help="largest n timed on default.qubit")
    ap.add_argument("--json", help="also write the results to this file")
    args = ap.parse_args()
    if not Path(args.binary).exists():
        sys.exit(f"error: {args.binary} not found: cargo build --release -p qimpc --bin qimpc-cosim")
    try:
        import pennylane as qml
        from pennylane import numpy as pnp
    except ImportError:
        sys.exit("error: pennylane is not importable: see bench/README.md for the venv")

    sizes = [int(s) for s in args.sizes.split(",")]
    rows = []
    for n in sizes:
        L = args.layers
        z0, of, og = ours(args.binary, n, L, args.budget)
        zl, lf, lg = pennylane(qml, pnp, n, L, "lightning.qubit", "adjoint", args.budget)
        if n <= args.default_qubit_max:
            zd, df, dg = pennylane(qml, pnp, n, L, "default.qubit", "backprop", args.budget)
        else:
            zd, df, dg = zl, float("nan"), float("nan")
        try:
            zq, qf, qg, _ = qulacs_times(n, L, args.budget)
        except ImportError:
            zq, qf, qg = z0, float("nan"), float("nan")
        agree = max(abs(a - b) for zz in (zl, zd, zq) for a, b in zip(z0, zz))
        row = dict(n=n, layers=L, ours_forward=of, ours_forward_vjp=og, lightning_forward=lf,
                   lightning_grad=lg, default_forward=df, default_grad=dg, qulacs_forward=qf,
                   qulacs_backprop=qg, max_readout_diff=agree)
        rows.append(row)
        print(f"n={n} done", file=sys.stderr, flush=True)

    print(f"\nseconds per call, single thread, L = {args.layers} "
          f"(pennylane {qml.__version__}); ratio = theirs / ours\n")
    head = ["n", "ours fwd", "ours fwd+vjp", "lq fwd", "lq adj grad", "dq fwd", "dq grad",
            "qulacs fwd", "qulacs bp", "lq grad/ours vjp", "lq fwd/ours fwd",
            "dq grad/ours vjp", "qulacs fwd/ours fwd", "qulacs bp/ours vjp", "agree"]
    table = [head]
    for r in rows:
        table.append([
            str(r["n"]), fmt(r["ours_forward"]), fmt(r["ours_forward_vjp"]),
            fmt(r["lightning_forward"]), fmt(r["lightning_grad"]),
            fmt(r["default_forward"]), fmt(r["default_grad"]),
            fmt(r["qulacs_forward"]), fmt(r["qulacs_backprop"]),
            ratio(r["lightning_grad"], r["ours_forward_vjp"]),
            ratio(r["lightning_forward"], r["ours_forward"]),
            ratio(r["default_grad"], r["ours_forward_vjp"]),
            ratio(r["qulacs_forward"], r["ours_forward"]),
            ratio(r["qulacs_backprop"], r["ours_forward_vjp"]),
            f"{r['max_readout_diff']:.1e}",
        ])
    widths = [max(len(row[i]) for row in table) for i in range(len(head))]
    for i, row in enumerate(table):
        print("  ".join(c.rjust(wd) for c, wd in zip(row, widths)))
        if i == 0:
            print("  ".join("-" * wd for wd in widths))
    if args.json:
        Path(args.json).write_text(json.dumps(rows, indent=1))


if __name__ == "__main__":
    main()
