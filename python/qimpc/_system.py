"""The closed loop as an SSP system: :func:`export_system` and :func:`cosim`."""

from __future__ import annotations

import os
from pathlib import Path
from typing import Optional, Union

import numpy as np

from . import _qimpc

_Path = Union[str, "os.PathLike[str]"]


def export_system(plant: _Path, controller: _Path, out: _Path) -> Path:
    """Writes the SSP 1.0 archive ``out`` of ``plant`` and ``controller``
    (two FMUs; ``Policy.export_controller`` writes the controller), as
    ``qimpc-cosim export-system``: every controller input connected from the
    plant output of its name, every output to the plant input of its name.
    fmpy's ``simulate_ssp`` runs it as it is. Returns ``out``."""
    return Path(_qimpc.export_system(plant, controller, out))


def cosim(
    ssp: _Path,
    scheme: str = "feedthrough",
    start_time: Optional[float] = None,
    stop_time: Optional[float] = None,
    step_size: Optional[float] = None,
    max_rows: Optional[int] = None,
) -> np.ndarray:
    """Runs the SSP system ``ssp`` with the project's fixed-step master, as
    ``qimpc-cosim cosim``; returns a numpy structured array with the
    columns of its CSV (``time``, then ``component.connector``).

    ``scheme="feedthrough"`` (the default) reads the outputs after
    initialisation and gives a component with direct feedthrough the
    inputs of the same communication point (the loop of ``evaluate``);
    ``"jacobi"`` is fmpy's (a one-step delay in a loop). Bad input raises
    ``ValueError``; a component that fails, ``RuntimeError``."""
    columns = _qimpc.cosim_columns(
        ssp, scheme, start_time, stop_time, step_size, max_rows
    )
    table = np.empty(len(columns[0][1]), dtype=[(n, np.float64) for n, _ in columns])
    for name, column in columns:
        table[name] = column
    return table
