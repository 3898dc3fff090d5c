"""qimpc.run and its result, Run."""

from __future__ import annotations

import json
import os
import sys
from pathlib import Path
from typing import Any, Callable, Dict, List, Optional, Union

import numpy as np

from . import _keywords, _qimpc

PathLike = Union[str, "os.PathLike[str]"]


class RunFailed(RuntimeError):
    """A run that failed part-way (an FMU error, a solver failure, results
    that could not be written). ``.run`` holds the partial results: every
    step before the failure, as the CLI writes them."""

    def __init__(self, message: str, run: "Run"):
        super().__init__(message)
        self.run = run


class Run:
    """The results of :func:`run`: what the CLI writes into its output
    folder, in memory.

    Attributes:
        trajectory: numpy structured array with the columns of
            ``trajectory.csv``: ``seed``, ``step``, ``time``, one per state,
            one per control, ``stage_cost``, ``training_loss`` (the last row
            of each seed holds x_T, the other fields NaN).
        summary: ``summary.json`` as a dict (per seed and mean/std over the
            seeds: ``summary["stats"]["j_cl"]["mean"]``).
        policy: the best seed's trained :class:`Policy` (None in classical
            mode or when no seed trained).
        policies: every trained seed's policy, by seed.
        out_dir: the output folder (None if it could not be written).
        errors: one line per failed seed.
    """

    def __init__(self, raw: Dict[str, Any]):
        self.summary: Dict[str, Any] = json.loads(raw["summary"])
        columns = raw["columns"]
        dtype = [(name, col.dtype) for name, col in columns]
        n = len(columns[0][1]) if columns else 0
        table = np.empty(n, dtype=dtype)
        for name, col in columns:
            table[name] = col
        self.trajectory: np.ndarray = table
        self.policies: Dict[int, _qimpc.Policy] = dict(raw["policies"])
        best = raw["best"]
        self.policy: Optional[_qimpc.Policy] = self.policies.get(best) if best is not None else None
        self.out_dir: Optional[Path] = Path(raw["out_dir"]) if raw["out_dir"] is not None else None
        self.errors: List[str] = list(raw["errors"])
        self.write_error: Optional[str] = raw["write_error"]
        self._target = raw["target"]
        self._figure: Dict[str, Any] = dict(raw.get("figure", {}))

    @property
    def failed(self) -> bool:
        """Whether a seed failed or the results could not be written."""
        return bool(self.summary["failed"]) or self.out_dir is None

    @property
    def states(self) -> List[str]:
        """The state names (columns of the trajectory)."""
        return list(self.summary["states"])

    @property
    def controls(self) -> List[str]:
        """The control names (columns of the trajectory)."""
        return list(self.summary["controls"])

    @property
    def j_cl(self) -> np.ndarray:
        """J_cl of each seed, in seed order."""
        return np.array([s["j_cl"] for s in self.summary["per_seed"]], dtype=np.float64)

    def to_pandas(self):
        """The trajectory as a pandas DataFrame (needs pandas)."""
        try:
            import pandas as pd
        except ImportError as e:  # pragma: no cover - depends on the machine
            raise ImportError("Run.to_pandas needs pandas: pip install pandas") from e
        return pd.DataFrame.from_records(self.trajectory)

    def plot(self, states: Optional[List[str]] = None, controls: Optional[List[str]] = None):
        """The run's figure at the standard of its SVGs (needs matplotlib):
        one panel per state and per control, the mean over seeds with a
        +-1 std band (one seed: its trace), targets dashed on top, comfort
        bands shaded, control bounds dashed, units on the axes, J_cl in the
        title. Returns the matplotlib figure."""
        from ._plot import run_figure

        return run_figure(self, states, controls)

    def __repr__(self) -> str:
        stats = self.summary.get("stats", {}).get("j_cl")
        j = f"{stats['mean']:.6g}" if stats else "n/a"
        return (
            f"Run({self.summary['id']!r}, mode={self.summary['mode']!r}, "
            f"seeds={self.summary['seeds']}, steps={self.summary['steps']}, J_cl mean={j}, "
            f"out_dir={str(self.out_dir)!r})"
        )


def _progress_bar(enabled):
    """A callback drawing the steps done on stderr, or None; a callable is
    used as it is."""
    if callable(enabled):
        return enabled
    if not enabled:
        return None
    try:
        from tqdm.auto import tqdm
    except ImportError:
        tqdm = None
    if tqdm is not None:
        bar = tqdm(total=0, unit="step")

        def update(done: int, total: int) -> None:
            if total and bar.total != total:
                bar.total = total
            bar.n = done
            bar.refresh()
            if total and done >= total:
                bar.close()

        return update

    def update(done: int, total: int) -> None:
        sys.stderr.write(f"\r{done}/{total} steps")
        if total and done >= total:
            sys.stderr.write("\n")
        sys.stderr.flush()

    return update


def run(
    fmu: PathLike,
    mode: Optional[str] = None,
    seeds: Optional[int] = None,
    config: Optional[PathLike] = None,
    *,
    progress: Union[bool, Callable[[int, int], None]] = False,
    **overrides: Any,
) -> Run:
    """Runs the main job, as ``qimpc-cosim --fmu FMU``: trains a VQC policy
    (or runs the classical NMPC) in closed loop with the plant FMU, writes
    the output folder (``results/<id>/<mode>/`` or ``out=``) and returns
    its contents.

    ``mode``, ``seeds``, ``config`` and every keyword in ``overrides`` are
    the CLI's flags with ``_`` for ``-`` (``horizon=``, ``layers=``,
    ``lr=``, ``step_size=``, ``init_policy=``, ``out=``, ...); the
    name=value flags take dicts (``target={"T1": 21.0}``,
    ``bounds={"P1": (0, 5)}``, ``param={"R": 0.6}``); None leaves the
    config's value. ``progress=True`` draws a progress bar (tqdm when
    installed); a callable is called as ``progress(done, total)`` (control
    steps over all seeds) from the calling thread while the run goes on. Ctrl-C stops every seed after its current step, writes the
    results so far and raises KeyboardInterrupt.

    Raises ValueError (bad settings, with the CLI's message; a misspelt
    keyword, naming the nearest one) before anything is written, RunFailed
    (with ``.run``) when the run failed.
    """
    settings = _settings("run", fmu, mode, seeds, config, overrides)
    raw = _qimpc.run_settings(settings, _progress_bar(progress))
    result = Run(raw)
    if result.out_dir is None:
        raise RunFailed(
            f"cannot write the results to {raw['target']}: {result.write_error}", result
        )
    if result.summary["failed"]:
        lines = "; ".join(result.errors)
        raise RunFailed(
            f"the run failed: {lines}; the results up to the failure are in {result.out_dir}",
            result,
        )
    return result


def _settings(where, fmu, mode, seeds, config, overrides):
    """The Rust settings of the keywords; a misspelt one raises ValueError."""
    _keywords.check(where, overrides, _keywords.names_of(_qimpc.settings, ("fmu",)))
    return _qimpc.settings(fmu, mode=mode, seeds=seeds, config=config, **overrides)


def resolved_config(
    fmu: PathLike,
    mode: Optional[str] = None,
    seeds: Optional[int] = None,
    config: Optional[PathLike] = None,
    *,
    as_toml: bool = False,
    **overrides: Any,
) -> Union[Dict[str, Any], str]:
    """The fully resolved configuration (the config, the keywords and what
    the FMU gives), as ``qimpc-cosim --print-config`` prints it: a dict of
    its tables (``cfg["mpc"]["horizon"]``), or with ``as_toml=True`` the
    TOML text (a config file that reproduces the run)."""
    settings = _settings("resolved_config", fmu, mode, seeds, config, overrides)
    if as_toml:
        return _qimpc.resolved_config(settings)
    return json.loads(_qimpc.resolved_config(settings, json=True))
