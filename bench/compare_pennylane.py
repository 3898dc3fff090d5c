#!/usr/bin/env python3
"""Time the paper's circuit in qimpc and in PennyLane / qulacs, side by side.

The circuit is the one of docs/algorithm.md section 1 as the golden files
use it: rxyz encoding of k = min(3, n) inputs, L layers of Rot on every
qubit, ring of CNOTs, readouts <Z_0..Z_{k-1}>. For each n it times

  ours        `qimpc-cosim circuit --bench K`: forward, and forward + adjoint
              VJP (gradient of w . <Z> in params and inputs, one backward sweep)
  lq core     like for like: lightning.qubit's C++ core through its bindings
              (StateVectorC128: one binding call per gate; then
              AdjointJacobianC128 on the final state with the one observable
              w . Z, i.e. lightning's device VJP: one backward sweep, the same
              work as ours)
  lq QNode    what a Python user pays: a QNode call (plain arrays), and
              qml.grad of w . <Z> in (x, params) with diff_method="adjoint"
              (device_vjp=False: lightning computes the three-readout Jacobian,
              then autograd contracts it)
  default     default.qubit (backprop): a QNode call and qml.grad
  qulacs      ParametricQuantumCircuit: update_quantum_state + expectations
              (no Python loop over parameters), and circuit.backprop(w . Z)
              (its own forward included)

and prints a table of seconds per call (fastest of up to 10 batches, for
every library alike) and the ratios against ours. It also checks that every
simulator gives the same readouts (column `agree`) and, up to n = 14, that
lightning's VJP equals ours (`vjp agree`).

Threads: --threads T pins this process and every child to cores 0..T-1 (as
`taskset -c 0-(T-1)`) and gives every library T threads (OMP_NUM_THREADS for
lightning and qulacs, QIMPC_THREADS for ours). --rss N,... measures the peak
resident set of one forward and of one forward + VJP at those n, each in a
fresh process (ours: the whole process; Python: the peak minus the resident
set after the imports, and the total).

It installs nothing. Make a venv once (see bench/README.md):

  python3 -m venv bench/.venv
  bench/.venv/bin/pip install pennylane==0.45.1 pennylane-lightning==0.45.0 qulacs==0.6.14

then build ours and run:

  cargo build --release -p qimpc --bin qimpc-cosim
  bench/.venv/bin/python bench/compare_pennylane.py [--sizes 4,10,14,20,24] [--layers 2] [--threads 1] [--rss 20,24]
"""

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent


CLOCK = time.perf_counter  # --clock cpu: time.process_time (this process's CPU seconds)


def timeit(fn, budget, max_reps=2000):
    """Seconds per call: one warm-up call, then up to 10 batches filling
    `budget` seconds; the fastest batch counts (robust to other processes on
    a shared machine, and the same rule `qimpc-cosim circuit --bench` uses)."""
    fn()
    t0 = CLOCK()
    fn()
    first = max(CLOCK() - t0, 1e-9)
    total = int(max(1, min(max_reps, budget / max(first, 1e-9))))
    batches = min(10, total)
    per = max(1, total // batches)
    best = first
    for _ in range(batches):
        t0 = CLOCK()
        for _ in range(per):
            fn()
        best = min(best, (CLOCK() - t0) / per)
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

    if n >= 22:
        res = run(3)
    else:
        probe = run(1)["timing"]
        reps = int(max(3, min(20000, budget / max(probe["vjp_s"], 1e-9))))
        res = run(reps)
    key = "_cpu_s" if CLOCK is time.process_time else "_s"
    return res["expvals"], res["timing"]["forward" + key], res["timing"]["vjp" + key]


def ours_cmd(binary, n, layers, vjp):
    """The command of one forward (or forward + VJP) of ours, for --rss."""
    k, x, p, w = inputs(n, layers)
    cmd = [
        str(binary), "circuit", "--qubits", str(n), "--layers", str(layers),
        "--x", ",".join(repr(float(v)) for v in x), "--readout", ",".join(map(str, range(k))),
        "--params", ",".join(repr(float(v)) for v in p), "--no-jacobian",
    ]
    return cmd + (["--bench", "1"] if vjp else [])


def ours_vjp(binary, n, layers):
    """Ours' d/dparams of w . <Z> (w = ones): the sum of the Jacobian's rows."""
    k, x, p, w = inputs(n, layers)
    cmd = [
        str(binary), "circuit", "--qubits", str(n), "--layers", str(layers),
        "--x", ",".join(repr(float(v)) for v in x), "--readout", ",".join(map(str, range(k))),
        "--params", ",".join(repr(float(v)) for v in p),
    ]
    out = json.loads(subprocess.run(cmd, check=True, capture_output=True, text=True).stdout)
    return np.sum(np.array(out["jacobian_params"]), axis=0)


def circuit_gates(n, layers):
    """The circuit as (name, wires, params) in PennyLane's conventions."""
    k, x, p, w = inputs(n, layers)
    gates = []
    for i in range(k):
        gates += [("RY", [i], [np.pi * x[i]]), ("RX", [i], [np.pi * (x[i] + 0.5)]),
                  ("RZ", [i], [np.pi * x[i] / 2])]
    for l in range(layers):
        for q in range(n):
            j = 3 * (l * n + q)
            gates.append(("Rot", [q], [float(p[j]), float(p[j + 1]), float(p[j + 2])]))
        if n == 2:
            gates.append(("CNOT", [0, 1], []))
        elif n > 2:
            gates += [("CNOT", [q, q + 1], []) for q in range(n - 1)] + [("CNOT", [n - 1, 0], [])]
    return gates


def lightning_core(n, layers):
    """Forward and forward + VJP through lightning.qubit's C++ bindings:
    returns (forward(), vjp(), d/dparams of the VJP)."""
    from pennylane_lightning.lightning_qubit_ops import MeasurementsC128, StateVectorC128
    from pennylane_lightning.lightning_qubit_ops.algorithms import (
        AdjointJacobianC128, create_ops_listC128)
    from pennylane_lightning.lightning_qubit_ops.observables import HamiltonianC128, NamedObsC128

    k, x, p, w = inputs(n, layers)
    gates = circuit_gates(n, layers)
    sv = StateVectorC128(n)
    calls = [(getattr(sv, name), wires, par) for name, wires, par in gates]
    meas = MeasurementsC128(sv)

    def forward():
        sv.resetStateVector()
        for f, wires, par in calls:
            f(wires, False, par)
        return [meas.expval("PauliZ", [i]) for i in range(k)]

    # lightning's adjoint has no Rot: PennyLane decomposes it for the
    # adjoint method into RZ(phi) RY(theta) RZ(omega), as done here
    vjp_gates = []
    for name, wires, par in gates:
        if name == "Rot":
            vjp_gates += [("RZ", wires, [par[0]]), ("RY", wires, [par[1]]), ("RZ", wires, [par[2]])]
        else:
            vjp_gates.append((name, wires, par))
    vjp_calls = [(getattr(sv, name), wires, par) for name, wires, par in vjp_gates]
    gates = vjp_gates
    m = len(gates)
    ops = create_ops_listC128([g[0] for g in gates], [g[2] for g in gates], [g[1] for g in gates],
                              [False] * m, [np.zeros(0, dtype=complex)] * m, [[]] * m, [[]] * m)
    ham = HamiltonianC128([float(v) for v in w], [NamedObsC128("PauliZ", [i]) for i in range(k)])
    n_par = sum(len(g[2]) for g in gates)
    adj = AdjointJacobianC128()

    def vjp():
        sv.resetStateVector()
        for f, wires, par in vjp_calls:
            f(wires, False, par)
        return adj(sv, [ham], ops, list(range(n_par)))

    return forward, vjp, n_par - 3 * n * layers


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
    if device is None:
        return [float("nan")] * min(3, n), float("nan"), float("nan")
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


def qulacs_times(n, layers, budget, backprop=True):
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
    obs = [Observable(n) for _ in range(k)]
    for wi, o in enumerate(obs):
        o.add_operator(1.0, f"Z {wi}")
    total = Observable(n)
    for wi in range(k):
        total.add_operator(float(w[wi]), f"Z {wi}")
    state = QuantumState(n)

    def forward():
        state.set_zero_state()
        c.update_quantum_state(state)
        return [o.get_expectation_value(state) for o in obs]

    z = [float(np.real(v)) for v in forward()]
    tf = timeit(forward, budget)
    tg = timeit(lambda: c.backprop(total), budget) if backprop else float("nan")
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


def rss_kib():
    """(current, peak) resident set of this process in KiB."""
    status = Path("/proc/self/status").read_text().split("\n")
    get = lambda key: int(next(l for l in status if l.startswith(key)).split()[1])  # noqa: E731
    return get("VmRSS:"), get("VmHWM:")


def rss_child(what, n, layers):
    """--rss-child: imports, then one call of `what`; prints the RSS after
    the imports and the peak (KiB) as JSON."""
    if what.startswith("lightning"):
        import pennylane_lightning.lightning_qubit_ops  # noqa: F401
    else:
        import qulacs  # noqa: F401
    base, _ = rss_kib()
    if what == "lightning-forward":
        forward, _, _ = lightning_core(n, layers)
        forward()
    elif what == "lightning-vjp":
        _, vjp, _ = lightning_core(n, layers)
        vjp()
    elif what == "qulacs-forward":
        qulacs_times(n, layers, 0.0, backprop=False)
    else:
        raise SystemExit(f"error: unknown --rss-child {what}")
    print(json.dumps({"after_imports_kib": base, "peak_kib": rss_kib()[1]}))


def peak_rss(cmd):
    """Peak RSS (KiB) of one child process, by GNU time (a child forked
    from this Python process would count the fork's copy of it)."""
    with tempfile.NamedTemporaryFile("r") as f:
        res = subprocess.run(["/usr/bin/time", "-o", f.name, "-f", "%M"] + cmd,
                             capture_output=True, text=True)
        if res.returncode != 0:
            raise SystemExit(f"error: {' '.join(cmd[:3])} ... failed: {res.stderr.strip()}")
        return int(f.read().split()[-1]), res.stdout


def load():
    return " ".join(f"{v:.2f}" for v in os.getloadavg())


def mib(kib):
    return f"{kib / 1024:.0f}"


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--sizes", default="4,6,10,14,18,20,22,24", help="qubit counts (comma separated)")
    ap.add_argument("--layers", type=int, default=2, help="layers L")
    ap.add_argument("--budget", type=float, default=0.5, help="seconds of timing per entry")
    ap.add_argument("--binary", default=str(ROOT / "target/release/qimpc-cosim"), help="qimpc-cosim to time")
    ap.add_argument("--threads", type=int, default=1,
                    help="threads for every library, pinned to cores 0..T-1 (default 1)")
    ap.add_argument("--clock", choices=["wall", "cpu"], default="wall",
                    help="wall clock, or CPU seconds of the timing process (robust to a loaded "
                         "machine; one thread only)")
    ap.add_argument("--default-qubit-max", type=int, default=14, help="largest n timed on default.qubit")
    ap.add_argument("--qnode-max", type=int, default=20,
                    help="largest n timed through lightning's Python QNode (its qml.grad computes "
                         "three Jacobian rows: about a minute per call at n = 24)")
    ap.add_argument("--qulacs-backprop-max", type=int, default=22, help="largest n timed on qulacs' backprop")
    ap.add_argument("--rss", default="", help="sizes at which to measure peak RSS (comma separated)")
    ap.add_argument("--rss-child", help=argparse.SUPPRESS)
    ap.add_argument("--n", type=int, help=argparse.SUPPRESS)
    ap.add_argument("--json", help="also write the results to this file")
    args = ap.parse_args()
    if args.rss_child:
        return rss_child(args.rss_child, args.n, args.layers)
    if not Path(args.binary).exists():
        sys.exit(f"error: {args.binary} not found: cargo build --release -p qimpc --bin qimpc-cosim")
    t = args.threads
    global CLOCK
    if args.clock == "cpu":
        if t != 1:
            sys.exit("error: --clock cpu sums the threads' CPU time: use it with --threads 1")
        CLOCK = time.process_time
    cores = sorted(os.sched_getaffinity(0))
    if t < 1 or t > len(cores):
        sys.exit(f"error: --threads {t}: this process may use {len(cores)} cores")
    os.sched_setaffinity(0, set(cores[:t]))
    for var in ("OMP_NUM_THREADS", "QULACS_NUM_THREADS", "QIMPC_THREADS"):
        os.environ[var] = str(t)
    try:
        import pennylane as qml
        from pennylane import numpy as pnp
    except ImportError:
        sys.exit("error: pennylane is not importable: see bench/README.md for the venv")

    sizes = [int(v) for v in args.sizes.split(",") if v]
    rows = []
    L = args.layers
    for n in sizes:
        load_before = load()
        z0, of, og = ours(args.binary, n, L, args.budget)
        forward, vjp, n_enc = lightning_core(n, L)
        zc = [float(v) for v in forward()]
        cf = timeit(forward, args.budget)
        cg = timeit(vjp, args.budget)
        vjp_diff = float("nan")
        if n <= 14:
            theirs = np.array(vjp())[n_enc:]
            vjp_diff = float(np.max(np.abs(theirs - ours_vjp(args.binary, n, L))))
        lq = "lightning.qubit" if n <= args.qnode_max else None
        zl, lf, lg = pennylane(qml, pnp, n, L, lq, "adjoint", args.budget)
        dq = "default.qubit" if n <= args.default_qubit_max else None
        zd, df, dg = pennylane(qml, pnp, n, L, dq, "backprop", args.budget)
        try:
            zq, qf, qg, _ = qulacs_times(n, L, args.budget, backprop=n <= args.qulacs_backprop_max)
        except ImportError:
            zq, qf, qg = z0, float("nan"), float("nan")
        agree = max(abs(a - b) for zz in (zc, zl, zd, zq) for a, b in zip(z0, zz) if b == b)
        row = dict(n=n, layers=L, threads=t, clock=args.clock, ours_forward=of, ours_forward_vjp=og,
                   core_forward=cf, core_forward_vjp=cg, lightning_forward=lf,
                   lightning_grad=lg, default_forward=df, default_grad=dg, qulacs_forward=qf,
                   qulacs_backprop=qg, max_readout_diff=agree, max_vjp_diff=vjp_diff,
                   load_before=load_before, load_after=load())
        rows.append(row)
        print(f"n={n} done (load {load_before} -> {row['load_after']})", file=sys.stderr, flush=True)

    print(f"\n{args.clock} seconds per call, {t} thread(s) pinned to cores {cores[:t]}, L = {L} "
          f"(pennylane {qml.__version__}); ratio = theirs / ours; load = 1/5/15-min average "
          "before each row\n")
    head = ["n", "ours fwd", "ours fwd+vjp", "core fwd", "core fwd+vjp", "core vjp/ours",
            "core fwd/ours", "QNode fwd", "QNode grad", "QNode grad/ours", "QNode fwd/ours",
            "dq grad", "qulacs fwd", "qulacs bp", "qulacs fwd/ours", "qulacs bp/ours",
            "agree", "vjp agree", "load"]
    table = [head]
    for r in rows:
        table.append([
            str(r["n"]), fmt(r["ours_forward"]), fmt(r["ours_forward_vjp"]),
            fmt(r["core_forward"]), fmt(r["core_forward_vjp"]),
            ratio(r["core_forward_vjp"], r["ours_forward_vjp"]),
            ratio(r["core_forward"], r["ours_forward"]),
            fmt(r["lightning_forward"]), fmt(r["lightning_grad"]),
            ratio(r["lightning_grad"], r["ours_forward_vjp"]),
            ratio(r["lightning_forward"], r["ours_forward"]),
            fmt(r["default_grad"]), fmt(r["qulacs_forward"]), fmt(r["qulacs_backprop"]),
            ratio(r["qulacs_forward"], r["ours_forward"]),
            ratio(r["qulacs_backprop"], r["ours_forward_vjp"]),
            f"{r['max_readout_diff']:.1e}",
            "-" if r["max_vjp_diff"] != r["max_vjp_diff"] else f"{r['max_vjp_diff']:.1e}",
            r["load_before"].split()[0],
        ])
    widths = [max(len(row[i]) for row in table) for i in range(len(head))]
    for i, row in enumerate(table):
        print("  ".join(c.rjust(wd) for c, wd in zip(row, widths)))
        if i == 0:
            print("  ".join("-" * wd for wd in widths))

    rss_rows = []
    for n in [int(v) for v in args.rss.split(",") if v]:
        me = [sys.executable, str(Path(__file__).resolve()), "--n", str(n), "--layers", str(L)]
        ours_f, _ = peak_rss(ours_cmd(args.binary, n, L, False))
        ours_v, _ = peak_rss(ours_cmd(args.binary, n, L, True))
        python = {}
        for what in ("lightning-forward", "lightning-vjp", "qulacs-forward"):
            _, out = peak_rss(me + ["--rss-child", what])
            python[what] = json.loads(out)
        limit = 1.1 * (16 << n) / 1024 + 20 * 1024
        rss_rows.append(dict(n=n, ours_forward_kib=ours_f, ours_vjp_kib=ours_v,
                             target_forward_kib=limit, target_vjp_kib=2 * limit, python=python))
    if rss_rows:
        print("\npeak RSS in MiB, one call in a fresh process (Python: above the imports / total); "
              "target forward 1.1 x 2^n x 16 B + 20 MiB, VJP twice that\n")
        head = ["n", "state", "ours fwd", "target", "ours fwd+vjp", "target",
                "lq core fwd", "lq core fwd+vjp", "qulacs fwd"]
        table = [head]
        for r in rss_rows:
            py = lambda k: (f"{mib(r['python'][k]['peak_kib'] - r['python'][k]['after_imports_kib'])}"  # noqa: E731
                            f" / {mib(r['python'][k]['peak_kib'])}")
            table.append([str(r["n"]), mib((16 << r["n"]) / 1024), mib(r["ours_forward_kib"]),
                          mib(r["target_forward_kib"]), mib(r["ours_vjp_kib"]), mib(r["target_vjp_kib"]),
                          py("lightning-forward"), py("lightning-vjp"), py("qulacs-forward")])
        widths = [max(len(row[i]) for row in table) for i in range(len(head))]
        for i, row in enumerate(table):
            print("  ".join(c.rjust(wd) for c, wd in zip(row, widths)))
            if i == 0:
                print("  ".join("-" * wd for wd in widths))
    if args.json:
        Path(args.json).write_text(json.dumps({"timing": rows, "rss": rss_rows}, indent=1))


if __name__ == "__main__":
    main()
