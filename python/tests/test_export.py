"""Policy.export_controller writes the FMU qimpc-cosim export-controller writes."""

import csv
import zipfile

import numpy as np
import pytest

import qimpc
from conftest import run_cli


@pytest.fixture(scope="module")
def trained(fmus, tmp_path_factory):
    d = tmp_path_factory.mktemp("export")
    run = qimpc.run(fmus / "room.fmu", seeds=1, steps=4, warmup=3, iterations=2,
                    out=d / "train", quiet=True)
    run.policy.save(d / "p.json")
    return d, qimpc.Policy.load(d / "p.json")


def test_export_equals_the_cli_and_runs_the_policy(trained, fmus, cosim, controller_library):
    try:
        import fmpy
        from fmpy.fmi2 import FMU2Slave
    except ImportError:
        pytest.fail("fmpy is not installed in this Python: `cargo xtask test` puts it in .venv")

    d, policy = trained
    plant = fmus / "room.fmu"
    # The model name is the file's stem: the same name in two folders.
    (d / "py").mkdir()
    (d / "cli").mkdir()
    py_fmu = policy.export_controller(d / "py" / "room_qimpc.fmu", plant=plant,
                                      library=controller_library)
    assert str(py_fmu) == str(d / "py" / "room_qimpc.fmu")
    cli_fmu = d / "cli" / "room_qimpc.fmu"
    p = run_cli(cosim, "export-controller", "--policy", d / "p.json", "--plant", plant,
                "--library", controller_library, "-o", cli_fmu, "--quiet")
    assert p.returncode == 0, p.stderr
    # The same resources, so the same description (the GUID is its hash).
    md_py = fmpy.read_model_description(str(py_fmu))
    md_cli = fmpy.read_model_description(str(cli_fmu))
    assert md_py.guid == md_cli.guid
    with zipfile.ZipFile(py_fmu) as a, zipfile.ZipFile(cli_fmu) as b:
        for name in ("modelDescription.xml", "resources/policy.json", "resources/controller.json"):
            assert a.read(name) == b.read(name), name
    inputs = [v for v in md_py.modelVariables if v.causality == "input"]
    outputs = [v for v in md_py.modelVariables if v.causality == "output"]
    assert [v.name for v in inputs] == policy.states
    assert [v.name for v in outputs] == policy.controls
    # One step in fmpy: the outputs are pi(x; theta) to the bit.
    unzipped = fmpy.extract(str(py_fmu))
    fmu = FMU2Slave(guid=md_py.guid, unzipDirectory=unzipped,
                    modelIdentifier=md_py.coSimulation.modelIdentifier, instanceName="c")
    fmu.instantiate()
    fmu.setupExperiment(startTime=0.0)
    fmu.enterInitializationMode()
    fmu.exitInitializationMode()
    for k, x in enumerate(([18.0, 18.5, 19.0], [22.0, 21.0, 20.5])):
        fmu.setReal([v.valueReference for v in inputs], x)
        fmu.doStep(currentCommunicationPoint=0.1 * k, communicationStepSize=0.1)
        u = fmu.getReal([v.valueReference for v in outputs])
        np.testing.assert_array_equal(u, policy.act(x))
    fmu.terminate()
    fmu.freeInstance()


def test_export_refuses_bad_input_naming_it(trained, fmus, controller_library, tmp_path):
    _, policy = trained
    with pytest.raises(ValueError, match="kind"):
        policy.export_controller(tmp_path / "x.fmu", kind="mpc", library=controller_library)
    with pytest.raises(ValueError, match="not among the outputs"):
        policy.export_controller(tmp_path / "x.fmu", plant=fmus / "tracking.fmu",
                                 library=controller_library)
    with pytest.raises(ValueError, match="no-such.so: no such file"):
        policy.export_controller(tmp_path / "x.fmu", library=tmp_path / "no-such.so")
    assert not (tmp_path / "x.fmu").exists()


def test_receding_export_equals_the_cli(trained, fmus, cosim, controller_library):
    d, policy = trained
    plant = fmus / "room.fmu"
    cfg = d / "room.toml"
    text = (fmus / "room.toml").read_text()
    cfg.write_text(text[: text.index("[receding]")]
                   + "[receding]\nhorizon = 3\niterations = 2\nwarmup_iterations = 0\n")
    (d / "rpy").mkdir()
    (d / "rcli").mkdir()
    py_fmu = policy.export_controller(d / "rpy" / "room_mpc.fmu", plant=plant, kind="receding",
                                      config=cfg, library=controller_library)
    cli_fmu = d / "rcli" / "room_mpc.fmu"
    p = run_cli(cosim, "export-controller", "--kind", "receding", "--policy", d / "p.json",
                "--plant", plant, "--config", cfg, "--library", controller_library,
                "-o", cli_fmu, "--quiet")
    assert p.returncode == 0, p.stderr
    with zipfile.ZipFile(py_fmu) as a, zipfile.ZipFile(cli_fmu) as b:
        for name in ("modelDescription.xml", "resources/policy.json", "resources/controller.json",
                     "resources/experiment.toml", "resources/model.fmu"):
            assert a.read(name) == b.read(name), name
        assert b"horizon = 3" in a.read("resources/experiment.toml")
    with pytest.raises(ValueError, match="needs --plant"):
        policy.export_controller(d / "x.fmu", kind="receding", library=controller_library)


@pytest.mark.parametrize("scheme", ["feedthrough", "jacobi"])
def test_export_system_and_cosim_equal_the_cli(trained, fmus, cosim, controller_library,
                                               tmp_path, scheme):
    d, policy = trained
    plant = fmus / "room.fmu"
    ctrl = policy.export_controller(tmp_path / "room_qimpc.fmu", plant=plant,
                                    library=controller_library)
    ssp = qimpc.export_system(plant, ctrl, tmp_path / "room_loop.ssp")
    assert ssp.is_file()
    table = qimpc.cosim(ssp, scheme=scheme, stop_time=1.0)
    p = run_cli(cosim, "cosim", ssp, "--scheme", scheme, "--stop-time", "1",
                "--output-file", tmp_path / "cli.csv")
    assert p.returncode == 0, p.stderr
    with open(tmp_path / "cli.csv", newline="") as f:
        header, *rows = list(csv.reader(f))
    rows = [[float(v) for v in r] for r in rows]
    assert list(table.dtype.names) == header
    assert len(table) == len(rows) > 5
    for j, name in enumerate(header):
        np.testing.assert_array_equal(table[name], [r[j] for r in rows], err_msg=name)
    # The controller's outputs are the policy of the plant's states.
    if scheme == "feedthrough":
        x = [table[0][f"plant.{s}"] for s in policy.states]
        u = [table[0][f"controller.{c}"] for c in policy.controls]
        np.testing.assert_array_equal(u, policy.act(x))


def test_cosim_refuses_bad_input_naming_it(tmp_path):
    with pytest.raises(ValueError, match="scheme"):
        qimpc.cosim(tmp_path / "x.ssp", scheme="gauss")
    with pytest.raises(ValueError, match="x.ssp"):
        qimpc.cosim(tmp_path / "x.ssp")
    with pytest.raises(ValueError, match="no-plant.fmu"):
        qimpc.export_system(tmp_path / "no-plant.fmu", tmp_path / "c.fmu", tmp_path / "l.ssp")


def test_the_installed_package_exports_with_the_library_it_carries(trained, fmus, tmp_path,
                                                                    monkeypatch):
    """What `pip install ./python` builds (the `bundled-controller` feature,
    as `maturin develop` here) exports a controller FMU with no library
    given anywhere: no `library=`, no QIMPC_CONTROLLER_LIBRARY, no
    qimpc-cosim on PATH."""
    assert qimpc._qimpc.BUNDLED_CONTROLLER, "the package was built without its controller library"
    monkeypatch.delenv("QIMPC_CONTROLLER_LIBRARY", raising=False)
    monkeypatch.setenv("PATH", str(tmp_path))
    _, policy = trained
    out = policy.export_controller(tmp_path / "room_qimpc.fmu", plant=fmus / "room.fmu")
    with zipfile.ZipFile(out) as z:
        names = z.namelist()
        lib = z.read("binaries/linux64/qimpc_controller.so")
    assert "modelDescription.xml" in names and "resources/policy.json" in names, names
    assert lib.startswith(b"\x7fELF") and len(lib) > 100_000
