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

Bad arguments raise :class:`ValueError` with the Rust error's text.
"""

from ._qimpc import Circuit, Policy, __version__
from ._run import Run, RunFailed, run, resolved_config
from ._sweep import grid, sweep
from ._system import cosim, export_system

__all__ = [
    "Circuit",
    "Policy",
    "Run",
    "RunFailed",
    "__version__",
    "cosim",
    "export_system",
    "grid",
    "resolved_config",
    "run",
    "sweep",
]
