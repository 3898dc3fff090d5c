"""qimpc.run returns what qimpc-cosim writes for the same settings."""

import csv
import json
import math
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

import qimpc
from conftest import run_cli


def read_csv(path):
    with open(path) as f:
        rows = list(csv.reader(f))
    return rows[0], rows[1:]


def cli_and_python(cosim, fmu, tmp_path, flags, keywords):
    cli_out = tmp_path / "cli"
    p = run_cli(cosim, "--fmu", fmu, "--out", cli_out, "--quiet", *flags)
    assert p.returncode == 0, p.stderr
    run = qimpc.run(fmu, out=tmp_path / "py", quiet=True, **keywords)
    return cli_out, run


@pytest.mark.parametrize(
    "plant, flags, keywords",
    [
        (
            "room",
            ["--seeds", "2", "--steps", "6", "--warmup", "5", "--iterations", "3"],
            dict(seeds=2, steps=6, warmup=5, iterations=3),
        ),
        (
            "tracking",
            ["--mode", "online", "--seeds", "2", "--steps", "8", "--lr", "0.05", "--target", "x1=0.5"],
            dict(mode="online", seeds=2, steps=8, lr=0.05, target={"x1": 0.5}),
        ),
        ("tracking", ["--mode", "classical", "--steps", "8"], dict(mode="classical", steps=8)),
        (
            "room",
            ["--seeds", "1", "--steps", "5", "--warmup", "3", "--iterations", "2",
             "--constraint", "T1=19:", "--estimation", "on"],
            dict(seeds=1, steps=5, warmup=3, iterations=2, constraint={"T1": (19.0, None)},
                 estimation=True),
        ),
    ],
)
def test_run_equals_the_cli(cosim, fmus, tmp_path, plant, flags, keywords):
    fmu = fmus / f"{plant}.fmu"
    cli_out, run = cli_and_python(cosim, fmu, tmp_path, flags, keywords)
    cli = json.loads((cli_out / "summary.json").read_text())
    # J_cl and every figure per seed, to the last digit.
    assert [s["j_cl"] for s in cli["per_seed"]] == list(run.j_cl)
    for a, b in zip(cli["per_seed"], run.summary["per_seed"]):
        for key in ("j_cl", "final_error", "bound_violations", "steps_completed", "final_params"):
            assert a[key] == b[key], key
    # The trajectory as trajectory.csv has it (times rounded there to 1e-9).
    header, rows = read_csv(cli_out / "trajectory.csv")
    assert list(run.trajectory.dtype.names) == header
    assert len(rows) == len(run.trajectory)
    for name in header:
        col = run.trajectory[name]
        want = np.array([float(r[header.index(name)]) if r[header.index(name)] else math.nan for r in rows])
        if name == "time":
            np.testing.assert_allclose(col, want, atol=1e-9)
        else:
            np.testing.assert_array_equal(col, want, err_msg=name)
    # What the Python run wrote is what it returned.
    written = json.loads((run.out_dir / "summary.json").read_text())
    assert [s["j_cl"] for s in written["per_seed"]] == list(run.j_cl)


def cli_error(cosim, *flags):
    p = run_cli(cosim, *flags)
    assert p.returncode == 2, (p.returncode, p.stderr)
    first = p.stderr.splitlines()[0]
    assert first.startswith("error: ")
    return first[len("error: "):]


@pytest.mark.parametrize(
    "flags, keywords",
    [
        (["--target", "T9=1"], dict(target={"T9": 1.0})),
        (["--mode", "online", "--horizon", "3"], dict(mode="online", horizon=3)),
        (["--lr", "-1"], dict(lr=-1.0)),
        (["--bounds", "P1=5:0"], dict(bounds={"P1": (5.0, 0.0)})),
        (["--seeds", "0"], dict(seeds=0)),
        (["--weights", "Q=1"], dict(weights={"Q": 1.0})),
    ],
)
def test_bad_settings_raise_value_error_with_the_cli_message(cosim, fmus, tmp_path, flags, keywords):
    fmu = fmus / "room.fmu"
    message = cli_error(cosim, "--fmu", fmu, "--out", tmp_path / "x", *flags)
    with pytest.raises(ValueError) as e:
        qimpc.run(fmu, out=tmp_path / "y", **keywords)
    assert str(e.value) == message
    assert not (tmp_path / "y").exists(), "nothing is written for bad settings"


def test_bad_keywords_name_themselves(fmus, tmp_path):
    fmu = fmus / "room.fmu"
    with pytest.raises(ValueError, match="^horizon: -2 is not a count"):
        qimpc.run(fmu, horizon=-2)
    with pytest.raises(ValueError, match="^mode: `fast` is not one of online, receding, classical"):
        qimpc.run(fmu, mode="fast")
    with pytest.raises(ValueError, match="cannot open"):
        qimpc.run(tmp_path / "missing.fmu")
    with pytest.raises(ValueError, match="^run: unknown keyword 'horizn'; did you mean 'horizon'"):
        qimpc.run(fmu, horizn=3)


def test_policy_saves_loads_and_acts_as_in_the_closed_loop(fmus, tmp_path):
    fmu = fmus / "room.fmu"
    run = qimpc.run(fmu, seeds=1, steps=4, warmup=3, iterations=2, out=tmp_path / "train", quiet=True)
    policy = run.policy
    assert policy is not None and policy.states == ["T1", "T2", "T3"]
    policy.save(tmp_path / "p.json")
    loaded = qimpc.Policy.load(tmp_path / "p.json")
    assert json.loads(loaded.to_json()) == json.loads(policy.to_json())
    np.testing.assert_array_equal(loaded.parameters, policy.parameters)
    # Frozen in closed loop (qimpc-cosim evaluate): u_0 = pi(x_0; theta).
    ev = loaded.evaluate(fmu, steps=3, out=tmp_path / "eval", quiet=True)
    first = ev.trajectory[0]
    x0 = [first[s] for s in loaded.states]
    np.testing.assert_array_equal(loaded.act(x0), [first[c] for c in loaded.controls])
    with pytest.raises(ValueError, match="expected 3 values"):
        loaded.act([1.0])
    with pytest.raises(ValueError, match="no-such.json"):
        qimpc.Policy.load(tmp_path / "no-such.json")


def _ignore_sigint():
    signal.signal(signal.SIGINT, signal.SIG_IGN)


# "ignored": the child inherits SIGINT ignored, as every command started with
# `&` from a script does (POSIX: no job control, so background jobs ignore
# SIGINT); Python then installs no KeyboardInterrupt handler and a SIGINT
# sent to the child is dropped. That was the flaky timeout of this test: it
# failed whenever the suite ran from such a shell (CI scripts, `nohup ... &`),
# and passed when rerun from a terminal. The child installs its handler
# itself, before the run starts, so every launch of the suite behaves alike.
@pytest.mark.parametrize("inherited", ["default", "ignored"])
def test_ctrl_c_stops_the_run_and_keeps_the_results(fmus, tmp_path, inherited):
    out, started = tmp_path / "out", tmp_path / "started"
    script = (
        "import pathlib, signal, qimpc\n"
        "signal.signal(signal.SIGINT, signal.default_int_handler)\n"
        f"mark = pathlib.Path({str(started)!r})\n"
        "def progress(done, total):\n"
        "    if done >= 3: mark.touch()\n"
        f"qimpc.run({str(fmus / 'room.fmu')!r}, seeds=1, steps=2000, warmup=1, out={str(out)!r},\n"
        "          quiet=True, progress=progress)\n"
    )
    p = subprocess.Popen(
        [sys.executable, "-c", script],
        stderr=subprocess.PIPE,
        text=True,
        preexec_fn=_ignore_sigint if inherited == "ignored" else None,
    )
    # Interrupt once a few steps are done (the handler is in place by then).
    deadline = time.time() + 300
    while time.time() < deadline and not started.exists() and p.poll() is None:
        time.sleep(0.02)
    assert started.exists(), "the run did not start"
    p.send_signal(signal.SIGINT)
    try:
        _, err = p.communicate(timeout=300)
    except subprocess.TimeoutExpired:
        p.kill()
        _, err = p.communicate()
        pytest.fail(f"the run did not stop within 300 s of SIGINT: {err}")
    assert p.returncode != 0
    assert "KeyboardInterrupt" in err, err
    summary = json.loads((out / "summary.json").read_text())
    assert summary["interrupted"] is True
    assert 0 < summary["per_seed"][0]["steps_completed"] < 2000
