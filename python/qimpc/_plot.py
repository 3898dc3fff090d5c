"""Figures at the standard of the SVGs the runs write: per state and per
control, the mean over seeds with a +-1 std band, targets dashed on top,
comfort bands shaded, control bounds dashed, units on the axes, J_cl in the
title. matplotlib is optional: only these functions import it."""

from __future__ import annotations

from typing import Any, Dict, List, Optional, Sequence

import numpy as np


def _pyplot():
    try:
        import matplotlib.pyplot as plt
    except ImportError as e:  # pragma: no cover - depends on the machine
        raise ImportError("plotting needs matplotlib: pip install matplotlib (or qimpc[plot])") from e
    return plt


def _label(name: str, unit: str) -> str:
    return f"{name} [{unit}]" if unit else name


def _mean_std(rows: List[np.ndarray]):
    """Mean and population std at each step over the seeds that reach it."""
    n = max(len(r) for r in rows)
    table = np.full((len(rows), n), np.nan)
    for i, r in enumerate(rows):
        table[i, : len(r)] = r
    import warnings

    with warnings.catch_warnings():
        # A step no seed has a value at (the controls' last row) is NaN.
        warnings.simplefilter("ignore", RuntimeWarning)
        mean = np.nanmean(table, axis=0)
        std = np.nanstd(table, axis=0)
    return mean, std


def run_figure(run, states: Optional[Sequence[str]] = None, controls: Optional[Sequence[str]] = None):
    """The figure of a :class:`qimpc.Run` (see :meth:`qimpc.Run.plot`)."""
    plt = _pyplot()
    fig_info: Dict[str, Any] = run._figure
    units: Dict[str, str] = fig_info.get("units", {})
    states = list(run.states if states is None else states)
    controls = list(run.controls if controls is None else controls)
    t = run.trajectory
    seeds = np.unique(t["seed"])
    by_seed = [t[t["seed"] == s] for s in seeds]
    longest = max(by_seed, key=len)
    time = longest["time"]
    rows = len(states) + len(controls)
    fig, axes = plt.subplots(rows, 1, sharex=True, figsize=(8, 1.9 * rows + 0.8), squeeze=False)
    axes = axes[:, 0]
    spread = f"mean ± 1 std over {len(seeds)} seeds" if len(seeds) > 1 else "1 seed"
    for ax, name in zip(axes, states + controls):
        is_control = name in controls
        mean, std = _mean_std([r[name] for r in by_seed])
        x_t = time[: len(mean)]
        if is_control:
            # Controls hold over each step; the last row (x_T) has none.
            # u_k holds over [t_k, t_k+1): the last one drawn to its end.
            ok = ~np.isnan(mean)
            t_u = np.append(x_t[ok], x_t[ok][-1] + run.summary["dt"]) if ok.any() else x_t[ok]
            m_u = np.append(mean[ok], mean[ok][-1:])
            s_u = np.append(std[ok], std[ok][-1:])
            ax.step(t_u, m_u, where="post", label=name, zorder=2)
            if len(seeds) > 1:
                ax.fill_between(t_u, m_u - s_u, m_u + s_u, step="post", alpha=0.25, zorder=1)
            lo, hi = fig_info.get("bounds", {}).get(name, (None, None))
            for b, what in ((lo, "min"), (hi, "max")):
                if b is not None and np.isfinite(b):
                    ax.axhline(b, color="0.3", linestyle="--", linewidth=1, label=f"bound ({what})", zorder=3)
        else:
            ax.plot(x_t, mean, label=name, zorder=2)
            if len(seeds) > 1:
                ax.fill_between(x_t, mean - std, mean + std, alpha=0.25, zorder=1)
            band = fig_info.get("comfort", {}).get(name)
            if band is not None:
                ax.axhspan(band[0], band[1], color="tab:green", alpha=0.12, label="comfort band", zorder=0)
            target = fig_info.get("targets", {}).get(name)
            if target is not None:
                n = min(len(target), len(x_t))
                # On top of the traces, so a converged trace does not hide it.
                ax.plot(x_t[:n], np.asarray(target)[:n], color="k", linestyle="--", linewidth=1.2,
                        label="target", zorder=4)
        ax.set_ylabel(_label(name, units.get(name, "")))
        ax.legend(fontsize="small", loc="center left", bbox_to_anchor=(1.01, 0.5))
        ax.grid(alpha=0.3)
    axes[-1].set_xlabel("time [s]")
    stats = run.summary.get("stats", {}).get("j_cl")
    if stats:
        j = f"J_cl = {stats['mean']:.4g}" + (f" ± {stats['std']:.2g}" if len(seeds) > 1 else "")
    else:
        j = "J_cl n/a"
    fig.suptitle(f"{run.summary['id']} ({run.summary['mode']}): {j}, {spread}")
    fig.tight_layout()
    return fig


def result_figure(result: np.ndarray, names: Optional[Sequence[str]] = None, units: Optional[Dict[str, str]] = None):
    """One panel per column of a structured array with a ``time`` field
    (what :func:`qimpc.simulate` and :func:`qimpc.cosim` return), as fmpy's
    ``plot_result``."""
    plt = _pyplot()
    if result.dtype.names is None or "time" not in result.dtype.names:
        raise ValueError("result: expected a structured array with a 'time' field (qimpc.simulate's)")
    names = [n for n in result.dtype.names if n != "time"] if names is None else list(names)
    for n in names:
        if n not in result.dtype.names:
            raise ValueError(f"names: the result has no column {n!r}")
    units = units or {}
    fig, axes = plt.subplots(max(len(names), 1), 1, sharex=True, figsize=(8, 1.6 * max(len(names), 1) + 0.6),
                             squeeze=False)
    for ax, name in zip(axes[:, 0], names):
        ax.plot(result["time"], result[name])
        ax.set_ylabel(_label(name, units.get(name, "")))
        ax.grid(alpha=0.3)
    axes[-1, 0].set_xlabel("time [s]")
    fig.tight_layout()
    return fig
