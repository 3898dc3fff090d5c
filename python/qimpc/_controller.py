"""qimpc.Controller: the run's controller, one step at a time, for a plant
the caller steps (do-mpc's ``mpc.make_step(x0)``)."""

from __future__ import annotations

import os
import tempfile
from pathlib import Path
from typing import Any, Mapping, NamedTuple, Optional, Sequence, Union

import numpy as np

from . import _qimpc
from ._run import _settings

_Path = Union[str, "os.PathLike[str]"]


class Prediction(NamedTuple):
    """The horizon of the last step: ``states`` (N + 1, n) from the
    measured x_k, ``controls`` (N, m), u_0 the one applied; ``time`` the
    N + 1 times from t_k."""

    time: np.ndarray
    states: np.ndarray
    controls: np.ndarray


class Controller:
    """The controller of ``qimpc.run(fmu, mode=..., **settings)`` without
    its loop: ``u = ctrl.make_step(x)`` once per control step (``ctrl.dt``
    seconds), the plant stepped by the caller.

    - ``mode="receding"`` (the default): QI-MPC, the VQC's parameters
      optimised over the horizon at each step, warm-started (as the receding
      controller FMU runs it);
    - ``mode="classical"``: the classical NMPC baseline;
    - ``policy=Policy`` (or a ``policy.json`` path): the frozen policy,
      u = pi(x; theta).

    The prediction model is the plant FMU (or ``model=``), one instance
    that follows the measured states. ``seed`` chooses theta_0 as a run's
    seed does; every other keyword is a :func:`qimpc.run` keyword
    (``horizon=``, ``iterations=``, ``target=``, ``bounds=``, ...).
    Nothing is written.
    """

    def __init__(
        self,
        fmu: _Path,
        mode: Optional[str] = None,
        *,
        policy: Union[None, "_qimpc.Policy", _Path] = None,
        seed: int = 0,
        config: Optional[_Path] = None,
        **settings: Any,
    ):
        self._tmp = None
        if policy is not None:
            if mode is not None:
                raise ValueError("mode and policy: give one (a policy runs frozen)")
            if isinstance(policy, _qimpc.Policy):
                path = policy.path
                if path is None:
                    # The run reads policies from files: a private copy.
                    self._tmp = tempfile.TemporaryDirectory(prefix="qimpc-controller-")
                    path = Path(self._tmp.name) / "policy.json"
                    policy.save(path)
                    policy = _qimpc.Policy.load(path)
            else:
                path = Path(policy)
            settings = dict(settings, init_policy=path, evaluate=True)
        box = _settings("Controller", fmu, mode, None, config, settings)
        self._c = _qimpc._Controller(box, seed)

    @property
    def kind(self) -> str:
        """``receding``, ``classical`` or ``policy`` (frozen)."""
        return self._c.kind

    @property
    def states(self):
        """The state names, in the order ``make_step`` takes them."""
        return self._c.states

    @property
    def controls(self):
        """The control names, in the order ``make_step`` returns them."""
        return self._c.controls

    @property
    def dt(self) -> float:
        """The control step (s): call ``make_step`` once per dt."""
        return self._c.dt

    @property
    def k(self) -> int:
        """The control step the next ``make_step`` solves."""
        return self._c.k

    @property
    def parameters(self) -> np.ndarray:
        """theta now (empty for classical)."""
        return self._c.parameters

    def make_step(self, x: Union[Sequence[float], np.ndarray, Mapping[str, float]]) -> np.ndarray:
        """u_k for the measured state ``x`` (values in ``states`` order, or a
        ``{name: value}`` dict); then on to step k + 1."""
        if isinstance(x, Mapping):
            missing = [s for s in self.states if s not in x]
            if missing:
                raise ValueError(f"x: no value for {', '.join(missing)} (states {', '.join(self.states)})")
            x = [x[s] for s in self.states]
        return self._c.make_step(np.asarray(x, dtype=np.float64))

    @property
    def predicted(self) -> Optional[Prediction]:
        """The last step's predicted horizon (:class:`Prediction`), None
        before the first step."""
        p = self._c.predicted
        if p is None:
            return None
        xs, us = p
        k = self._c.k - 1
        time = self._c.t0 + (k + np.arange(len(xs))) * self.dt
        return Prediction(time, xs, us)

    def reset(self) -> None:
        """Back to step 0: theta_0 (or the policy's), the optimiser and warm
        starts as new, a fresh prediction model."""
        self._c.reset()

    def __repr__(self) -> str:
        return f"Controller(kind={self.kind!r}, states={self.states}, controls={self.controls}, dt={self.dt}, k={self.k})"
