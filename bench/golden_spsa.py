"""Golden SPSA gradients from PennyLane's qml.gradients.spsa_grad.

Writes tests/data/golden/spsa.json: for a few circuits of docs/algorithm.md
section 1, the Jacobians of the readouts in the parameters and the inputs as
spsa_grad computes them (central strategy, approx_order 2) with a fixed step
h and fixed Rademacher directions, passed through spsa_grad's `sampler`.
controller/tests/spsa.rs reproduces them to 1e-12.

The directions have one entry per trainable tape parameter. The QNode below
queues the gates in the simulator's slot order (per layer and qubit: the
encoding rotations, then Rot(phi, theta, omega)); gates on different qubits
commute, so this is the circuit of the spec, and the tape parameters are the
simulator's angle slots in the same order.

    python3 -m venv bench/.venv && bench/.venv/bin/pip install pennylane==0.45.1
    bench/.venv/bin/python bench/golden_spsa.py
"""

import json
import sys
from pathlib import Path

import pennylane as qml
from pennylane import numpy as pnp
import numpy as np

CASES = [
    # id, n_qubits, layers, encoding, entangler, reupload, n_inputs, readouts, h, directions
    ("n2_L1_hadamard_ry_ring", 2, 1, "hadamard-ry", "ring", False, 2, [0], 0.1, 1),
    ("n4_L2_rxyz_ring", 4, 2, "rxyz", "ring", False, 3, [0, 1, 2], 0.2, 1),
    ("n3_L2_ry_chain_reupload", 3, 2, "ry", "chain", True, 2, [0, 1], 0.05, 3),
    ("n6_L4_rxyz_ring_room", 6, 4, "rxyz", "ring", False, 3, [0, 1, 2], 0.2, 4),
    ("n5_L2_rxyz_none", 5, 2, "rxyz", "none", False, 5, [4, 1], 0.3, 2),
]


def encode(encoding, x, q):
    if encoding == "rxyz":
        qml.RY(np.pi * x[q], wires=q)
        qml.RX(np.pi * (x[q] + 0.5), wires=q)
        qml.RZ(np.pi * x[q] / 2, wires=q)
    elif encoding == "hadamard-ry":
        qml.Hadamard(wires=q)
        qml.RY(x[q], wires=q)
    elif encoding == "ry":
        qml.RY(np.pi * x[q], wires=q)
    else:
        raise ValueError(encoding)


def entangle(entangler, n):
    if entangler == "none" or n == 1:
        return
    for q in range(n - 1):
        qml.CNOT(wires=[q, q + 1])
    if entangler == "ring" and n > 2:
        qml.CNOT(wires=[n - 1, 0])


def slots_per_encoding(encoding):
    return {"rxyz": 3, "hadamard-ry": 1, "ry": 1}[encoding]


def build(case):
    cid, n, layers, encoding, entangler, reupload, k, readouts, h, ndir = case
    dev = qml.device("default.qubit", wires=n)

    @qml.qnode(dev, diff_method=None)
    def circuit(x, params):
        for layer in range(layers):
            for q in range(n):
                if (layer == 0 or reupload) and q < k:
                    encode(encoding, x, q)
                j = 3 * (layer * n + q)
                qml.Rot(params[j], params[j + 1], params[j + 2], wires=q)
            entangle(entangler, n)
        return [qml.expval(qml.PauliZ(w)) for w in readouts]

    return circuit


def main():
    root = Path(__file__).resolve().parent.parent
    out = root / "tests/data/golden/spsa.json"
    rng = np.random.default_rng(20261215)
    cases = []
    for case in CASES:
        cid, n, layers, encoding, entangler, reupload, k, readouts, h, ndir = case
        n_params = 3 * n * layers
        enc_layers = layers if reupload else 1
        n_slots = n_params + enc_layers * k * slots_per_encoding(encoding)
        x = rng.uniform(-0.8, 0.8, size=k)
        params = rng.uniform(-np.pi, np.pi, size=n_params)
        directions = rng.choice([-1.0, 1.0], size=(ndir, n_slots))

        used = []

        # spsa_grad perturbs only `indices`, the parameters it does not find
        # to have zero gradient from the circuit graph; the others stay 0
        def sampler(indices, num_params, idx_rep, rng=None):
            assert num_params == n_slots, (num_params, n_slots)
            d = np.zeros(num_params)
            d[indices] = directions[idx_rep][indices]
            used.append(d)
            return d.copy()

        circuit = build(case)
        xa = pnp.array(x, requires_grad=True)
        pa = pnp.array(params, requires_grad=True)
        expvals = [float(v) for v in circuit(xa, pa)]
        jac = qml.gradients.spsa_grad(
            circuit, h=h, num_directions=ndir, sampler=sampler
        )(xa, pa)
        # one (d/dx, d/dparams) pair per readout; one readout gives the pair alone
        if len(readouts) == 1:
            jac = (jac,)
        d_x = [np.asarray(jac[w][0], dtype=float).tolist() for w in range(len(readouts))]
        d_p = [np.asarray(jac[w][1], dtype=float).tolist() for w in range(len(readouts))]
        assert len(used) == ndir
        assert all(len(r) == k for r in d_x) and all(len(r) == n_params for r in d_p)
        cases.append(
            {
                "id": cid,
                "n_qubits": n,
                "layers": layers,
                "encoding": encoding,
                "entangler": entangler,
                "reupload": reupload,
                "readout_qubits": readouts,
                "x": x.tolist(),
                "params": params.tolist(),
                "h": h,
                "directions": np.array(used).tolist(),
                "expvals": expvals,
                "jacobian_params": d_p,
                "jacobian_x": d_x,
            }
        )
        print(f"{cid}: {n_slots} slots, {ndir} direction(s), h = {h}", file=sys.stderr)
    doc = {
        "title": "SPSA Jacobians of the readouts, qml.gradients.spsa_grad with given directions",
        "pennylane": qml.__version__,
        "generator": "bench/golden_spsa.py",
        "conventions": (
            "spsa_grad(h=h, num_directions=len(directions), approx_order=2, strategy='center', "
            "sampler=the given directions); directions have one entry per angle slot in circuit "
            "order (per layer and qubit: encoding angles, then phi, theta, omega), 0 where "
            "spsa_grad leaves a parameter out (outside the readouts' causal cone); x and params "
            "are trainable; jacobian_params[w][j] = d<Z_w>/dparams_j, jacobian_x[w][i] = "
            "d<Z_w>/dx_i; parameters flattened (layer, qubit, phi/theta/omega)"
        ),
        "tolerance": 1e-12,
        "cases": cases,
    }
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(doc, indent=1) + "\n")
    print(f"wrote {out.relative_to(root)}", file=sys.stderr)


if __name__ == "__main__":
    main()
