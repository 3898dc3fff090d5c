"""qimpc.simulate and qimpc.info: one FMU, as fmpy's ``simulate_fmu`` and
``read_model_description`` (the Rust host, no subprocess)."""

from __future__ import annotations

import os
from typing import Any, Dict, List, Mapping, Optional, Sequence, Union

import numpy as np

from . import _keywords, _qimpc

_Path = Union[str, "os.PathLike[str]"]


class _Record:
    """Attributes from a dict (``md.coSimulation.modelIdentifier``)."""

    def __init__(self, d: Mapping[str, Any]):
        for k, v in d.items():
            setattr(self, k, _Record(v) if isinstance(v, dict) else v)

    def to_dict(self) -> Dict[str, Any]:
        out = {}
        for k, v in vars(self).items():
            if isinstance(v, _Record):
                v = v.to_dict()
            elif isinstance(v, list):
                v = [x.to_dict() if isinstance(x, _Record) else x for x in v]
            out[k] = v
        return out

    def __repr__(self) -> str:
        fields = ", ".join(f"{k}={v!r}" for k, v in vars(self).items() if not isinstance(v, (list, _Record)))
        return f"{type(self).__name__}({fields})"


class ScalarVariable(_Record):
    """One variable: ``name``, ``valueReference``, ``causality``,
    ``variability``, ``initial``, ``type``, ``start``, ``unit``, ``min``,
    ``max``, ``nominal``, ``description``, ``declaredType``,
    ``derivative``, ``dimensions`` (FMI 3.0 arrays)."""


class ModelDescription(_Record):
    """What an FMU declares, with fmpy's attribute names: ``fmiVersion``,
    ``modelName``, ``guid``, ``description``, ``generationTool``,
    ``numberOfEventIndicators``, ``numberOfContinuousStates``,
    ``platforms``, ``coSimulation`` and ``modelExchange`` (None when
    absent; ``.modelIdentifier``, ``.canGetAndSetFMUstate``, ...),
    ``defaultExperiment`` (``.startTime``, ``.stopTime``, ``.tolerance``,
    ``.stepSize``), ``modelVariables`` (:class:`ScalarVariable` list).
    ``to_dict()`` gives it all as plain dicts."""

    def __init__(self, d: Mapping[str, Any]):
        d = dict(d)
        variables = d.pop("modelVariables")
        super().__init__(d)
        self.modelVariables: List[ScalarVariable] = [ScalarVariable(v) for v in variables]

    def variable(self, name: str) -> ScalarVariable:
        """The variable ``name`` (KeyError naming the nearest ones)."""
        for v in self.modelVariables:
            if v.name == name:
                return v
        import difflib

        near = difflib.get_close_matches(name, [v.name for v in self.modelVariables], n=3)
        raise KeyError(f"{self.modelName} has no variable {name!r}" + (f"; did you mean {near}?" if near else ""))


def info(fmu: _Path) -> ModelDescription:
    """What ``fmu`` (a ``.fmu`` archive or an extracted folder) declares,
    as ``qimpc-cosim info`` prints it and fmpy's
    ``read_model_description`` returns it; nothing is unpacked or loaded.
    Raises ValueError for an unreadable FMU or description."""
    return ModelDescription(_qimpc.info(fmu))


def _text(name: str, value: Any) -> str:
    if isinstance(value, (bool, np.bool_)):
        return "true" if value else "false"
    if isinstance(value, (int, float, np.integer, np.floating)):
        return repr(float(value)) if isinstance(value, (float, np.floating)) else str(int(value))
    if isinstance(value, str):
        return value
    raise TypeError(f"start_values[{name!r}]: expected a number, a bool or a string, not {type(value).__name__}")


def _input_table(input: np.ndarray):
    names = input.dtype.names
    if names is None or names[0] != "time":
        raise ValueError("input: expected a structured array whose first field is 'time' (as fmpy takes it)")
    return (list(names[1:]), np.asarray(input["time"], dtype=float).tolist(),
            [np.asarray(input[n], dtype=float).tolist() for n in names[1:]])


_FMI_TYPES = {None: None, "CoSimulation": "cs", "ModelExchange": "me", "cs": "cs", "me": "me"}


def simulate(
    fmu: _Path,
    start_time: Optional[float] = None,
    stop_time: Optional[float] = None,
    output_interval: Optional[float] = None,
    relative_tolerance: Optional[float] = None,
    start_values: Optional[Mapping[str, Any]] = None,
    input: Optional[np.ndarray] = None,
    output: Optional[Sequence[str]] = None,
    *,
    step_size: Optional[float] = None,
    fmi_type: Optional[str] = None,
    solver: str = "bdf",
    max_rows: Optional[int] = None,
    debug_logging: bool = False,
    early_return_allowed: bool = False,
    **unknown: Any,
) -> np.ndarray:
    """Simulates ``fmu`` as ``qimpc-cosim simulate`` and fmpy's
    ``simulate_fmu`` do; returns a numpy structured array, ``time`` first,
    then the outputs (or ``output``), float64 / int32 / bool by type.

    Times default to the FMU's DefaultExperiment; the step
    (``output_interval``, or ``step_size``: the same) to its stepSize,
    doubled until there are at most 1000 steps, as in fmpy.
    ``start_values`` is ``{name: value}``; ``input`` a structured array with
    ``time`` first (continuous Real inputs interpolated linearly, the rest
    held; a repeated time is an event). ``fmi_type`` is "CoSimulation" or
    "ModelExchange" (then ``solver``: euler, tsit45, bdf, esdirk34).
    ``early_return_allowed`` (FMI 3.0 Co-Simulation, as fmpy's keyword) lets
    the FMU return early from a step where it declares it may.

    Raises ValueError for bad arguments (naming the keyword), RuntimeError
    when the FMU fails.
    """
    if unknown:
        _keywords.check("simulate", unknown, _keywords.names_of(simulate, ("fmu",)))
    if step_size is not None and output_interval is not None and step_size != output_interval:
        raise ValueError("step_size and output_interval: give one (they are the same step)")
    if fmi_type not in _FMI_TYPES:
        raise ValueError(f"fmi_type: {fmi_type!r}: expected 'CoSimulation' or 'ModelExchange'")
    values = [(k, _text(k, v)) for k, v in (start_values or {}).items()]
    columns = _qimpc.simulate_columns(
        fmu,
        start_time=start_time,
        stop_time=stop_time,
        output_interval=output_interval if output_interval is not None else step_size,
        relative_tolerance=relative_tolerance,
        start_values=values,
        input=None if input is None else _input_table(input),
        output=None if output is None else list(output),
        max_rows=max_rows,
        interface=_FMI_TYPES[fmi_type],
        solver=solver,
        debug_logging=debug_logging,
        early_return=early_return_allowed,
    )
    n = len(columns[0][1])
    dtype = [(name, np.asarray(col).dtype if not isinstance(col, list) else object) for name, col in columns]
    table = np.empty(n, dtype=dtype)
    for name, col in columns:
        table[name] = col
    return table
