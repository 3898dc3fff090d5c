"""examples/python/qimpc.ipynb runs top to bottom (nbclient, a fresh kernel
of this Python): it trains, plots, steps the controller in a loop of its
own and exports it."""

import os

import nbformat
from nbclient import NotebookClient

from conftest import ROOT


def test_the_notebook_runs(fmus, controller_library, tmp_path, monkeypatch):
    path = ROOT / "examples" / "python" / "qimpc.ipynb"
    nb = nbformat.read(path, as_version=4)
    # The kernel inherits these: where the FMUs and the controller library are.
    monkeypatch.setenv("QIMPC_FMUS", str(fmus.resolve()))
    monkeypatch.setenv("QIMPC_CONTROLLER_LIBRARY", str(controller_library.resolve()))
    monkeypatch.setenv("MPLBACKEND", "Agg")
    client = NotebookClient(nb, timeout=600, kernel_name="python3",
                            resources={"metadata": {"path": str(tmp_path)}})
    client.execute()
    outputs = "".join(
        o.get("text", "") for c in nb.cells if c.cell_type == "code" for o in c.get("outputs", [])
    )
    assert "the run's controls: True" in outputs, outputs
    assert ".T1'" in outputs and ".P1'" in outputs
    assert not any(p.name != "qimpc.ipynb" for p in (ROOT / "examples" / "python").glob("*.fmu"))
