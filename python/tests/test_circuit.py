"""qimpc.Circuit: the golden circuits, the CLI's numbers, shots, errors."""

import json

import numpy as np
import pytest

import qimpc
from conftest import run_cli


def cases(golden):
    return json.loads((golden / "circuits.json").read_text())["cases"]


def make(case, **kw):
    return qimpc.Circuit(
        case["n_qubits"],
        case["layers"],
        encoding=case["encoding"],
        entangler=case["entangler"],
        reupload=case["reupload"],
        readout=case["readout_qubits"],
        **kw,
    )


def test_golden_circuits_to_1e_10(golden):
    all_cases = cases(golden)
    assert all_cases, "no golden cases"
    for case in all_cases:
        for gradient in ("adjoint", "parameter-shift"):
            c = make(case, gradient=gradient)
            x, p = np.array(case["x"]), np.array(case["params"])
            np.testing.assert_allclose(c.expval(x, p), case["expvals"], rtol=0, atol=1e-10, err_msg=case["id"])
            z, jp, jx = c.jacobian(x, p)
            np.testing.assert_allclose(z, case["expvals"], rtol=0, atol=1e-10)
            np.testing.assert_allclose(jp, case["jacobian_params"], rtol=0, atol=1e-10, err_msg=case["id"])
            np.testing.assert_allclose(jx, case["jacobian_x"], rtol=0, atol=1e-10, err_msg=case["id"])
            # The VJP is the cotangent times the Jacobian.
            w = np.linspace(-1.0, 1.0, len(case["readout_qubits"]))
            zv, dp, dx = c.vjp(x, p, w)
            np.testing.assert_array_equal(zv, z)
            np.testing.assert_allclose(dp, w @ jp, rtol=0, atol=1e-12)
            np.testing.assert_allclose(dx, w @ jx, rtol=0, atol=1e-12)


def test_same_numbers_and_drawing_as_the_cli(cosim):
    x = [0.3, -0.2, 0.7, 0.1]
    flags = ["--qubits", "5", "--layers", "2", "--entangler", "chain", "--readout", "0,2",
             "--x", ",".join(map(str, x))]
    p = run_cli(cosim, "circuit", *flags)
    assert p.returncode == 0, p.stderr
    cli = json.loads(p.stdout)
    c = qimpc.Circuit(5, 2, entangler="chain", readout=[0, 2])
    z, jp, jx = c.jacobian(x, cli["params"])
    assert list(z) == cli["expvals"]
    assert jp.tolist() == cli["jacobian_params"]
    assert jx.tolist() == cli["jacobian_x"]
    drawn = run_cli(cosim, "circuit", *flags, "--draw")
    assert c.draw(x) == drawn.stdout


def test_shots_are_seeded_and_near_the_exact_values():
    x, p = np.array([0.4, -0.1]), 0.1 * np.arange(1, 25)
    exact = qimpc.Circuit(4, 2, readout=[0, 1]).expval(x, p)
    a = qimpc.Circuit(4, 2, readout=[0, 1], shots=20000, seed=7)
    b = qimpc.Circuit(4, 2, readout=[0, 1], shots=20000, seed=7)
    c = qimpc.Circuit(4, 2, readout=[0, 1], shots=20000, seed=8)
    za, zb, zc = a.expval(x, p), b.expval(x, p), c.expval(x, p)
    np.testing.assert_array_equal(za, zb)
    assert not np.array_equal(za, zc)
    # Hoeffding: |error| <= 0.05 with probability 1 - 2 exp(-25) per readout.
    assert np.max(np.abs(za - exact)) < 0.05
    assert a.gradient == "parameter-shift"
    _, dp, _ = a.vjp(x, p, [1.0, 0.0])
    _, dp_exact, _ = qimpc.Circuit(4, 2, readout=[0, 1]).vjp(x, p, [1.0, 0.0])
    assert np.max(np.abs(dp - dp_exact)) < 0.2


def test_inputs_need_not_be_float64_arrays():
    c = qimpc.Circuit(3, 1)
    p = 0.1 * np.arange(1, 10)
    want = c.expval(np.array([0.5, 0.0]), p)
    np.testing.assert_array_equal(c.expval([0.5, 0], list(p)), want)
    np.testing.assert_array_equal(c.expval(np.array([0.5, 0.0, 9.0])[:2], p), want)
    np.testing.assert_array_equal(c.expval(np.array([[0.5, 9.0], [0.0, 9.0]])[:, 0], p), want)


def test_bad_arguments_raise_value_error_with_the_rust_message():
    with pytest.raises(ValueError, match="^invalid circuit: `n_qubits`: must be at least 1$"):
        qimpc.Circuit(0)
    with pytest.raises(ValueError, match="^encoding: `rx` is not one of"):
        qimpc.Circuit(2, encoding="rx")
    with pytest.raises(ValueError, match="adjoint needs exact expectations"):
        qimpc.Circuit(2, shots=10, gradient="adjoint")
    c = qimpc.Circuit(2, 1)
    with pytest.raises(ValueError, match="^wrong length of `params`: expected 6, got 2$"):
        c.expval([0.1], [0.1, 0.2])
    with pytest.raises(ValueError, match="^wrong length of `cotangent`: expected 1, got 2$"):
        c.vjp([0.1], np.zeros(6), [1.0, 2.0])
    with pytest.raises(ValueError, match="is not finite"):
        c.expval([np.nan], np.zeros(6))
    with pytest.raises(TypeError, match="^x: expected a 1-D sequence"):
        c.expval("ab", np.zeros(6))


def pennylane_circuit(qml, n, layers, entangler, readout, x, params):
    dev = qml.device("default.qubit", wires=n)

    @qml.qnode(dev)
    def f(x, params):
        for i, xi in enumerate(x):
            qml.RY(np.pi * xi, wires=i)
            qml.RX(np.pi * (xi + 0.5), wires=i)
            qml.RZ(np.pi * xi / 2, wires=i)
        for l in range(layers):
            for q in range(n):
                j = 3 * (l * n + q)
                qml.Rot(params[j], params[j + 1], params[j + 2], wires=q)
            if n > 1:
                for q in range(n - 1):
                    qml.CNOT(wires=[q, q + 1])
                if entangler == "ring" and n > 2:
                    qml.CNOT(wires=[n - 1, 0])
        return [qml.expval(qml.PauliZ(w)) for w in readout]

    return np.array(f(x, params))


def test_random_circuits_equal_pennylane():
    qml = pytest.importorskip("pennylane", reason="PennyLane is not installed")
    rng = np.random.default_rng(3)
    for _ in range(4):
        n, layers = int(rng.integers(2, 6)), int(rng.integers(1, 4))
        entangler = str(rng.choice(["ring", "chain"]))
        x = rng.uniform(-1, 1, size=int(rng.integers(1, n + 1)))
        params = rng.uniform(-np.pi, np.pi, size=3 * n * layers)
        readout = list(range(int(rng.integers(1, n + 1))))
        ours = qimpc.Circuit(n, layers, entangler=entangler, readout=readout).expval(x, params)
        np.testing.assert_allclose(
            ours, pennylane_circuit(qml, n, layers, entangler, readout, x, params), atol=1e-10
        )
