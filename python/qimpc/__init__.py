"""qimpc: quantum-inspired model predictive control over FMI co-simulation.

The Rust library ``qimpc`` from Python. Every number comes from the Rust
code; this package shapes the results into numpy arrays.

- :func:`run` -- the main job (``qimpc-cosim --fmu ...``), every CLI flag
  as a keyword; returns a :class:`Run` (trajectory, summary, policy).
- :class:`Policy` -- a saved policy (``policy.json``): load, save, act,
  evaluate, export as a controller FMU.
- :class:`Circuit` -- the variational circuit: readouts, Jacobians and
  vector-Jacobian products on numpy arrays, exact or with shots.
- :func:`export_system`, :func:`cosim` -- the closed loop of a plant FMU
  and a controller FMU (``Policy.export_controller``) as an SSP archive,
  and the project's fixed-step master over it.
- :func:`sweep` -- a grid of runs, locally or as Ray tasks, gathered into
  one table.
- :class:`Controller` -- the run's controller one step at a time
  (``u = ctrl.make_step(x)``, ``ctrl.predicted``, ``ctrl.reset()``) for a
  plant you step yourself.
- :func:`simulate`, :func:`info` -- one FMU simulated (a structured array)
  and what it declares, as fmpy's ``simulate_fmu`` and
  ``read_model_description``; :func:`plot` draws a run or a result.

Bad arguments raise :class:`ValueError` with the Rust error's text (a
misspelt keyword names the nearest one).
"""

from ._controller import Controller, Prediction
from ._qimpc import Circuit, Policy, __version__
from ._run import Run, RunFailed, run, resolved_config
from ._simulate import ModelDescription, ScalarVariable, info, simulate
from ._sweep import grid, sweep
from ._system import cosim, export_system


def plot(result, names=None, **options):
    """Draws ``result`` (needs matplotlib): a :class:`Run` as
    :meth:`Run.plot` does (``states=``, ``controls=``), or a structured
    array with a ``time`` field (:func:`simulate`, :func:`cosim`) one panel
    per column, as fmpy's ``plot_result`` (``names=``; ``units={name:
    unit}``, or ``fmu=`` to read them from its description). Returns the
    figure."""
    from ._plot import result_figure, run_figure

    if isinstance(result, Run):
        if names is not None:
            options.setdefault("states", [n for n in names if n in result.states])
            options.setdefault("controls", [n for n in names if n in result.controls])
        return run_figure(result, **options)
    units = options.pop("units", None)
    fmu = options.pop("fmu", None)
    if options:
        from . import _keywords

        _keywords.check("plot", options, ["names", "units", "fmu", "states", "controls"])
    if units is None and fmu is not None:
        units = {v.name: v.unit or "" for v in info(fmu).modelVariables}
    return result_figure(result, names, units)


__all__ = [
    "Circuit",
    "Controller",
    "ModelDescription",
    "Policy",
    "Prediction",
    "Run",
    "RunFailed",
    "__version__",
    "cosim",
    "export_system",
    "grid",
    "info",
    "plot",
    "resolved_config",
    "run",
    "ScalarVariable",
    "simulate",
    "sweep",
]
