"""What the neighbours (fmpy, do-mpc) offer, in qimpc: simulate, info,
plot, a Controller stepped from outside, keyword checks, resolved_config."""

import csv
import json
import os
import signal
import subprocess
import sys
import tomllib

import fmpy
import numpy as np
import pytest

import qimpc
from conftest import run_cli
from plant import FmpyPlant


def test_simulate_equals_the_cli(fmus, cosim, tmp_path):
    fmu = fmus / "room.fmu"
    out = tmp_path / "room.csv"
    p = run_cli(cosim, "simulate", fmu, "--stop-time", "2", "--start-values", "P1=3",
                "--output-file", out)
    assert p.returncode == 0, p.stderr
    with open(out) as f:
        rows = list(csv.reader(f))
    r = qimpc.simulate(fmu, stop_time=2.0, start_values={"P1": 3.0})
    assert list(r.dtype.names) == rows[0]
    assert len(r) == len(rows) - 1
    for j, name in enumerate(rows[0]):
        np.testing.assert_allclose(r[name], [float(row[j]) for row in rows[1:]], rtol=1e-12,
                                   err_msg=name)


def test_simulate_takes_an_input_table_and_names_bad_keywords(fmus):
    fmu = fmus / "room.fmu"
    u = np.array([(0.0, 10.0), (1.0, 10.0)], dtype=[("time", "f8"), ("P1", "f8")])
    heated = qimpc.simulate(fmu, stop_time=1.0, input=u, output=["T1"])
    cold = qimpc.simulate(fmu, stop_time=1.0, output=["T1"])
    assert heated.dtype.names == ("time", "T1")
    assert heated["T1"][-1] > cold["T1"][-1]
    with pytest.raises(ValueError, match="output: .* has no variable \"T9\""):
        qimpc.simulate(fmu, output=["T9"])
    with pytest.raises(ValueError, match="unknown keyword 'stop_tme'; did you mean 'stop_time'"):
        qimpc.simulate(fmu, stop_tme=3)
    with pytest.raises(ValueError, match="fmi_type"):
        qimpc.simulate(fmu, fmi_type="CS")


def test_info_equals_fmpys_model_description(fmus):
    for plant in ("room", "tracking"):
        fmu = fmus / f"{plant}.fmu"
        ours, theirs = qimpc.info(fmu), fmpy.read_model_description(str(fmu))
        for key in ("fmiVersion", "modelName", "guid", "description", "generationTool",
                    "numberOfEventIndicators"):
            assert getattr(ours, key) == getattr(theirs, key), key
        assert ours.coSimulation.modelIdentifier == theirs.coSimulation.modelIdentifier
        assert ours.defaultExperiment.stopTime == float(theirs.defaultExperiment.stopTime)
        assert ours.defaultExperiment.stepSize == float(theirs.defaultExperiment.stepSize)
        assert len(ours.modelVariables) == len(theirs.modelVariables)
        for a, b in zip(ours.modelVariables, theirs.modelVariables):
            assert (a.name, a.valueReference, a.causality, a.variability, a.type, a.unit) == (
                b.name, b.valueReference, b.causality, b.variability, b.type, b.unit)
            if b.start is not None:
                assert a.start == pytest.approx(float(b.start)), a.name
        assert json.dumps(ours.to_dict())  # plain data all through
    with pytest.raises(ValueError, match="no-such.fmu"):
        qimpc.info(fmus / "no-such.fmu")


@pytest.mark.parametrize("call", ["run", "resolved_config", "Controller"])
def test_a_misspelt_keyword_is_a_value_error_naming_the_nearest(fmus, call):
    with pytest.raises(ValueError, match=f"^{call}: unknown keyword 'horizn'; did you mean 'horizon'\\?$"):
        getattr(qimpc, call)(fmus / "room.fmu", horizn=3)


def test_resolved_config_is_a_dict_of_the_toml(fmus):
    fmu = fmus / "room.fmu"
    cfg = qimpc.resolved_config(fmu, horizon=7)
    assert isinstance(cfg, dict)
    assert cfg["receding"]["horizon"] == 7
    assert cfg == tomllib.loads(qimpc.resolved_config(fmu, horizon=7, as_toml=True))


def drive(ctrl, plant, steps):
    """The user's loop: measure, make_step, step the plant."""
    us = []
    for _ in range(steps):
        u = ctrl.make_step(plant.x())
        us.append(u)
        plant.step(u)
    return np.array(us)


@pytest.mark.parametrize("mode, keywords", [
    ("receding", dict(horizon=4, iterations=2, warmup=3)),
    ("classical", dict(horizon=4)),
])
def test_controller_in_a_hand_written_loop_is_the_run(fmus, tmp_path, mode, keywords):
    fmu = fmus / "room.fmu"
    steps = 4
    run = qimpc.run(fmu, mode=mode, seeds=1, steps=steps, out=tmp_path / "run", quiet=True,
                    **keywords)
    want = np.array([[row[c] for c in run.controls] for row in run.trajectory[:steps]])
    ctrl = qimpc.Controller(fmu, mode=mode, **keywords)
    assert ctrl.kind == mode and ctrl.states == run.states and ctrl.controls == run.controls
    plant = FmpyPlant(fmu, ctrl.states, ctrl.controls, ctrl.dt)
    got = drive(ctrl, plant, steps)
    np.testing.assert_allclose(got, want, rtol=1e-9, atol=1e-12)
    # The prediction the last control came from: x_k first, u_k first.
    pred = ctrl.predicted
    assert pred.states.shape == (5, 3) and pred.controls.shape == (4, 3)
    np.testing.assert_array_equal(pred.controls[0], got[-1])
    assert pred.time[0] == pytest.approx((steps - 1) * ctrl.dt)
    # reset: the same controls again from the same plant start.
    ctrl.reset()
    assert ctrl.k == 0 and ctrl.predicted is None
    plant.close()
    plant = FmpyPlant(fmu, ctrl.states, ctrl.controls, ctrl.dt)
    np.testing.assert_array_equal(drive(ctrl, plant, steps), got)
    plant.close()
    assert not (tmp_path / "results").exists()


def test_controller_of_a_frozen_policy_acts_as_the_policy(fmus, tmp_path):
    fmu = fmus / "room.fmu"
    run = qimpc.run(fmu, seeds=1, steps=3, warmup=2, iterations=2, out=tmp_path / "t", quiet=True)
    ctrl = qimpc.Controller(fmu, policy=run.policy)
    assert ctrl.kind == "policy"
    np.testing.assert_array_equal(ctrl.parameters, run.policy.parameters)
    for x in ([18.0, 19.0, 20.0], {"T1": 22.0, "T2": 21.0, "T3": 23.5}):
        u = ctrl.make_step(x)
        xs = [x[s] for s in ctrl.states] if isinstance(x, dict) else x
        np.testing.assert_array_equal(u, run.policy.act(xs))
        np.testing.assert_array_equal(ctrl.predicted.states[0], xs)
    with pytest.raises(ValueError, match="x: expected 3 values"):
        ctrl.make_step([1.0])
    with pytest.raises(ValueError, match="x: no value for T3"):
        ctrl.make_step({"T1": 1.0, "T2": 2.0})
    with pytest.raises(ValueError, match="not `online`"):
        qimpc.Controller(fmu, mode="online")


def test_run_plot_has_units_targets_bounds_bands_and_j_cl(fmus, tmp_path):
    import matplotlib

    matplotlib.use("Agg")
    from matplotlib.collections import PolyCollection

    fmu = fmus / "room.fmu"
    two = qimpc.run(fmu, seeds=2, steps=4, warmup=2, iterations=2, out=tmp_path / "two", quiet=True)
    fig = two.plot()
    axes = fig.axes
    assert [a.get_ylabel() for a in axes] == [
        "T1 [degC]", "T2 [degC]", "T3 [degC]", "P1 [W]", "P2 [W]", "P3 [W]"]
    title = fig._suptitle.get_text()
    assert "J_cl = " in title and "over 2 seeds" in title
    labels = [t.get_text() for t in axes[0].get_legend().get_texts()]
    assert "target" in labels and "comfort band" in labels
    assert "bound (max)" in [t.get_text() for t in axes[3].get_legend().get_texts()]
    target = [l for l in axes[0].get_lines() if l.get_label() == "target"][0]
    assert set(target.get_ydata()) == {22.0}
    assert target.get_zorder() > max(l.get_zorder() for l in axes[0].get_lines() if l is not target)
    assert any(isinstance(c, PolyCollection) for c in axes[0].collections), "no std band"
    one = qimpc.run(fmu, seeds=1, steps=3, warmup=2, iterations=2, out=tmp_path / "one", quiet=True)
    fig = qimpc.plot(one)
    assert "1 seed" in fig._suptitle.get_text() and "±" not in fig._suptitle.get_text()
    assert not any(isinstance(c, PolyCollection) for c in fig.axes[0].collections)
    sim = qimpc.simulate(fmu, stop_time=1.0)
    fig = qimpc.plot(sim, fmu=fmu)
    assert [a.get_ylabel() for a in fig.axes] == ["T1 [degC]", "T2 [degC]", "T3 [degC]"]


@pytest.fixture(scope="module")
def trained_loop(fmus, controller_library, tmp_path_factory):
    """The SSP archive of room and a controller FMU of a short training."""
    d = tmp_path_factory.mktemp("loop")
    run = qimpc.run(fmus / "room.fmu", seeds=1, steps=3, warmup=2, iterations=2,
                    out=d / "train", quiet=True)
    ctrl = run.policy.export_controller(d / "room_qimpc.fmu", plant=fmus / "room.fmu",
                                        library=controller_library)
    return qimpc.export_system(fmus / "room.fmu", ctrl, d / "loop.ssp")


def test_ctrl_c_stops_cosim(trained_loop, tmp_path):
    """qimpc.cosim ends at its next communication point on SIGINT (it ran
    on to the end before). The run asked for would take far longer than
    the test's patience, so only an interrupted run ends in time."""
    ssp = trained_loop
    ready = tmp_path / "ready"
    script = (
        "import os, pathlib, signal, threading, qimpc\n"
        "signal.signal(signal.SIGINT, signal.default_int_handler)\n"
        f"mark = pathlib.Path({str(ready)!r})\n"
        "def interrupt():\n"
        "    mark.touch()\n"
        "    os.kill(os.getpid(), signal.SIGINT)\n"
        "threading.Timer(1.0, interrupt).start()\n"
        f"qimpc.cosim({str(ssp)!r}, stop_time=1e7, step_size=0.1, max_rows=200_000_000)\n"
        "print('finished')\n"
    )
    p = subprocess.Popen([sys.executable, "-c", script], stdout=subprocess.PIPE,
                         stderr=subprocess.PIPE, text=True)
    try:
        out, err = p.communicate(timeout=120)
    except subprocess.TimeoutExpired:
        p.kill()
        p.communicate()
        pytest.fail("qimpc.cosim still running 120 s after SIGINT")
    assert ready.exists(), err
    assert p.returncode != 0 and "KeyboardInterrupt" in err, err
    assert "finished" not in out


def test_a_missing_controller_library_is_named_by_its_keyword(fmus, tmp_path, monkeypatch):
    run = qimpc.run(fmus / "room.fmu", seeds=1, steps=2, warmup=1, iterations=1,
                    out=tmp_path / "train", quiet=True)
    with pytest.raises(ValueError, match=r"^library=.*no-such\.so: no such file$"):
        run.policy.export_controller(tmp_path / "c.fmu", library=tmp_path / "no-such.so")
    monkeypatch.setenv("QIMPC_CONTROLLER_LIBRARY", str(tmp_path / "gone.so"))
    with pytest.raises(ValueError, match=r"^QIMPC_CONTROLLER_LIBRARY=.*gone\.so: no such file$"):
        run.policy.export_controller(tmp_path / "c.fmu")
