"""Writes qml.draw's drawings of the project's circuits into this folder,
the expectations of the wrapping tests in controller/sim/src/circuit/draw.rs:

    python3 -m venv /tmp/pl && /tmp/pl/bin/pip install pennylane==0.45.1
    /tmp/pl/bin/python tests/data/qml_draw/draw.py

The circuit is the one of docs/algorithm.md section 1 (rxyz encoding,
L layers of Rot, ring of CNOTs, <Z> readouts), parameters 0.1 (j + 1).
"""

import pathlib

import numpy as np
import pennylane as qml

HERE = pathlib.Path(__file__).parent


def circuit(n, layers, x, readouts):
    dev = qml.device("default.qubit", wires=n)

    @qml.qnode(dev)
    def f(p):
        for i, xi in enumerate(x):
            qml.RY(np.pi * xi, wires=i)
            qml.RX(np.pi * (xi + 0.5), wires=i)
            qml.RZ(np.pi * xi / 2, wires=i)
        for l in range(layers):
            for q in range(n):
                j = 3 * (l * n + q)
                qml.Rot(p[j], p[j + 1], p[j + 2], wires=q)
            for q in range(n - 1):
                qml.CNOT(wires=[q, q + 1])
            qml.CNOT(wires=[n - 1, 0])
        return [qml.expval(qml.PauliZ(w)) for w in readouts]

    return f


CASES = {
    # room's receding policy (models/room.toml [policy]) at x0 = (18, 20, 23) degC
    "room": dict(n=6, layers=4, x=[-0.8, -0.4, 0.2], readouts=[0, 1, 2]),
    # ten wires, one layer: the readouts wrap into a block of their own
    "tracking": dict(n=10, layers=1, x=[0.3, -0.2], readouts=[0, 1]),
    # eleven wires: labels right-justified (" 0: ")
    "n11": dict(n=11, layers=1, x=[0.1], readouts=[0]),
}

for name, c in CASES.items():
    f = circuit(**c)
    p = np.array([0.1 * (j + 1) for j in range(3 * c["n"] * c["layers"])])
    for max_length in (100, 40):
        text = qml.draw(f, decimals=2, max_length=max_length)(p)
        (HERE / f"{name}_{max_length}.txt").write_text(text + "\n", encoding="utf-8")
