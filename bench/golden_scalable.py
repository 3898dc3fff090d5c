"""Golden values of the two scalable policy designs, from PennyLane.

Writes tests/data/golden/scalable.json: for a few cases of each design, the
readouts z and their Jacobians in the parameters and in the normalised
inputs, as PennyLane 0.45.1 (default.qubit, backprop, exact) computes them.
controller/tests/golden_scalable.rs reproduces them to 1e-10 / 1e-9.

- `amplitude` (controller/sim/src/circuit/amplitude.rs, the paper's Lemma 6):
  qml.StatePrep of a_{2i} = cos(phi_i)/sqrt(K), a_{2i+1} = sin(phi_i)/sqrt(K),
  phi_i = pi/4 (x_i + 1), zeros past K, on n = ceil(log2 K) + 1 wires; L
  layers of qml.Rot on every wire and the entangler; z_c = (p(c, 0) -
  p(c, 1)) / (p(c, 0) + p(c, 1)) from qml.probs, which the script checks
  equals the quotient of the Pauli Z word sums
  sum_S (-1)^|S & c| <Z^S Z_v> / sum_S (-1)^|S & c| <Z^S> from qml.expval.
- `blocks` (controller/sim/src/circuit/blocks.rs): zones in blocks of k, each
  block the section 1 circuit of docs/algorithm.md on k + 2h wires encoding
  zones b k - h .. b k + k + h - 1 (0 past the ends), <Z> on the wires of
  the zones it owns; per-block or shared parameters.

    python3 -m venv bench/.venv && bench/.venv/bin/pip install pennylane==0.45.1
    bench/.venv/bin/python bench/golden_scalable.py
"""

import json
import math
import sys
from pathlib import Path

import numpy as np
import pennylane as qml
from pennylane import numpy as pnp

AMPLITUDE = [
    # id, K (values = controls), layers, entangler
    ("amp_K3_L2_ring", 3, 2, "ring"),
    ("amp_K5_L3_chain", 5, 3, "chain"),
    ("amp_K8_L2_ring", 8, 2, "ring"),
    ("amp_K24_L1_ring", 24, 1, "ring"),
]

BLOCKS = [
    # id, K zones, block k, halo h, shared, layers, encoding, entangler
    ("blk_K8_k4_h1_L2", 8, 4, 1, False, 2, "rxyz", "ring"),
    ("blk_K6_k4_h1_shared", 6, 4, 1, True, 2, "rxyz", "ring"),
    ("blk_K5_k2_h0_ry_chain", 5, 2, 0, False, 2, "ry", "chain"),
    ("blk_K3_k4_h1_L1", 3, 4, 1, False, 1, "rxyz", "ring"),
]


def entangle(entangler, n):
    if entangler == "none" or n == 1:
        return
    for q in range(n - 1):
        qml.CNOT(wires=[q, q + 1])
    if entangler == "ring" and n > 2:
        qml.CNOT(wires=[n - 1, 0])


def encode(encoding, x, q):
    if encoding == "rxyz":
        qml.RY(np.pi * x[q], wires=q)
        qml.RX(np.pi * (x[q] + 0.5), wires=q)
        qml.RZ(np.pi * x[q] / 2, wires=q)
    elif encoding == "ry":
        qml.RY(np.pi * x[q], wires=q)
    else:
        raise ValueError(encoding)


def layers_of(params, n, layers, entangler):
    for layer in range(layers):
        for q in range(n):
            j = 3 * (layer * n + q)
            qml.Rot(params[j], params[j + 1], params[j + 2], wires=q)
        entangle(entangler, n)


def amplitude_case(case, rng):
    cid, k, layers, entangler = case
    n = math.ceil(math.log2(k)) + 1 if k > 1 else 1
    dev = qml.device("default.qubit", wires=n)

    def amplitudes(x):
        phi = np.pi / 4 * (x + 1)
        pairs = pnp.stack([pnp.cos(phi), pnp.sin(phi)], axis=1).flatten()
        pad = pnp.zeros(2**n - 2 * k, requires_grad=False)
        return pnp.concatenate([pairs, pad]) / np.sqrt(k)

    @qml.qnode(dev, diff_method="backprop")
    def probs(x, params):
        qml.StatePrep(amplitudes(x), wires=range(n))
        layers_of(params, n, layers, entangler)
        return qml.probs(wires=range(n))

    def word(s, value):
        ops = [qml.PauliZ(n - 1)] if value else []
        for q in range(n - 1):
            if (s >> (n - 2 - q)) & 1:
                ops.append(qml.PauliZ(q))
        if not ops:
            return qml.Identity(0)
        return qml.prod(*ops) if len(ops) > 1 else ops[0]

    words = [word(s, True) for s in range(2 ** (n - 1))]
    words += [word(s, False) for s in range(2 ** (n - 1))]

    @qml.qnode(dev, diff_method="backprop")
    def pauli_words(x, params):
        qml.StatePrep(amplitudes(x), wires=range(n))
        layers_of(params, n, layers, entangler)
        return [qml.expval(w) for w in words]

    def z(x, params):
        p = probs(x, params)
        return pnp.stack([(p[2 * c] - p[2 * c + 1]) / (p[2 * c] + p[2 * c + 1]) for c in range(k)])

    x = pnp.array(rng.uniform(-0.8, 0.8, size=k), requires_grad=True)
    params = pnp.array(rng.uniform(-np.pi, np.pi, size=3 * n * layers), requires_grad=True)
    zs = np.asarray(z(x, params), dtype=float)
    w = np.asarray(pauli_words(x, params), dtype=float)
    half = 2 ** (n - 1)
    sign = lambda s, c: (-1) ** bin(s & c).count("1")
    from_words = [
        sum(sign(s, c) * w[s] for s in range(half)) / sum(sign(s, c) * w[half + s] for s in range(half))
        for c in range(k)
    ]
    assert np.allclose(zs, from_words, atol=1e-12), (zs, from_words)
    jx, jp = qml.jacobian(z, argnums=[0, 1])(x, params)
    print(f"{cid}: {n} qubits, {len(params)} parameters", file=sys.stderr)
    return {
        "id": cid,
        "design": "amplitude",
        "values": k,
        "layers": layers,
        "entangler": entangler,
        "n_qubits": n,
        "x": np.asarray(x).tolist(),
        "params": np.asarray(params).tolist(),
        "expvals": zs.tolist(),
        "jacobian_params": np.asarray(jp, dtype=float).tolist(),
        "jacobian_x": np.asarray(jx, dtype=float).tolist(),
    }


def blocks_case(case, rng):
    cid, k_zones, block, halo, shared, layers, encoding, entangler = case
    nq = block + 2 * halo
    n_blocks = -(-k_zones // block)
    per_block = 3 * nq * layers
    n_params = per_block if shared else per_block * n_blocks
    dev = qml.device("default.qubit", wires=nq)

    def qnode(owned):
        @qml.qnode(dev, diff_method="backprop")
        def circuit(xb, pb):
            for layer in range(layers):
                for q in range(nq):
                    if layer == 0:
                        encode(encoding, xb, q)
                    j = 3 * (layer * nq + q)
                    qml.Rot(pb[j], pb[j + 1], pb[j + 2], wires=q)
                entangle(entangler, nq)
            return [qml.expval(qml.PauliZ(halo + r)) for r in range(owned)]

        return circuit

    def z(x, params):
        out = []
        for b in range(n_blocks):
            first = b * block
            owned = min(block, k_zones - first)
            zones = [first - halo + q for q in range(nq)]
            xb = pnp.stack([x[i] if 0 <= i < k_zones else 0.0 * x[0] for i in zones])
            pb = params[:per_block] if shared else params[b * per_block:(b + 1) * per_block]
            out.extend(qnode(owned)(xb, pb))
        return pnp.stack(out)

    x = pnp.array(rng.uniform(-0.8, 0.8, size=k_zones), requires_grad=True)
    params = pnp.array(rng.uniform(-np.pi, np.pi, size=n_params), requires_grad=True)
    zs = np.asarray(z(x, params), dtype=float)
    jx, jp = qml.jacobian(z, argnums=[0, 1])(x, params)
    print(f"{cid}: {n_blocks} blocks of {nq} qubits, {n_params} parameters", file=sys.stderr)
    return {
        "id": cid,
        "design": "blocks",
        "zones": k_zones,
        "block": block,
        "halo": halo,
        "shared": shared,
        "layers": layers,
        "encoding": encoding,
        "entangler": entangler,
        "x": np.asarray(x).tolist(),
        "params": np.asarray(params).tolist(),
        "expvals": zs.tolist(),
        "jacobian_params": np.asarray(jp, dtype=float).tolist(),
        "jacobian_x": np.asarray(jx, dtype=float).tolist(),
    }


def main():
    root = Path(__file__).resolve().parent.parent
    out = root / "tests/data/golden/scalable.json"
    rng = np.random.default_rng(20261215)
    cases = [amplitude_case(c, rng) for c in AMPLITUDE]
    cases += [blocks_case(c, rng) for c in BLOCKS]
    doc = {
        "generator": "bench/golden_scalable.py",
        "pennylane": qml.__version__,
        "device": "default.qubit, diff_method=backprop, exact",
        "cases": cases,
    }
    out.write_text(json.dumps(doc, indent=1) + "\n")
    print(f"wrote {out} ({len(cases)} cases)", file=sys.stderr)


if __name__ == "__main__":
    main()
