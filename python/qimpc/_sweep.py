"""qimpc.sweep: many runs as independent jobs, locally or as Ray tasks,
gathered into one table."""

from __future__ import annotations

import itertools
import os
import shutil
import sys
import tempfile
import time
from pathlib import Path
from typing import Any, Dict, Iterable, List, Mapping, Optional, Sequence, Union

import numpy as np

from ._run import run as _run

#: The result columns of a sweep's table, one row per job and seed.
RESULTS = (
    ("seed", np.int64),
    ("j_cl", np.float64),
    ("final_error", np.float64),
    ("bound_violations", np.int64),
    ("time_outside_comfort", np.float64),
    ("steps_completed", np.int64),
    ("wall_seconds", np.float64),
    ("failed", np.bool_),
)


def grid(**axes: Sequence[Any]) -> List[Dict[str, Any]]:
    """The cartesian product of the axes as a list of settings:
    ``grid(fmu=[a, b], lr=[0.1, 0.05])`` gives four jobs."""
    names = list(axes)
    return [dict(zip(names, values)) for values in itertools.product(*(axes[n] for n in names))]


def _jobs(spec: Union[Mapping[str, Sequence[Any]], Iterable[Mapping[str, Any]]]) -> List[Dict[str, Any]]:
    if isinstance(spec, Mapping):
        return grid(**spec)
    return [dict(job) for job in spec]


def _rows(settings: Dict[str, Any], summary: Dict[str, Any]) -> List[Dict[str, Any]]:
    rows = []
    for s in summary["per_seed"]:
        row = dict(settings)
        row.update(
            seed=s["seed"],
            j_cl=s["j_cl"],
            final_error=s["final_error"],
            bound_violations=s["bound_violations"],
            time_outside_comfort=(
                np.nan if s["time_outside_comfort"] is None else s["time_outside_comfort"]
            ),
            steps_completed=s["steps_completed"],
            wall_seconds=s["wall_seconds"],
            failed=s["failed"],
        )
        rows.append(row)
    return rows


def _run_job(settings: Dict[str, Any], files: Optional[Dict[str, bytes]], out: Optional[str]):
    """One job: writes the shipped files (the FMU and its config, by name)
    into a fresh folder when given, runs, returns the rows of the table."""
    work = tempfile.mkdtemp(prefix="qimpc-job-")
    try:
        kw = dict(settings)
        if files is not None:
            for key, (name, data) in files.items():
                path = os.path.join(work, name)
                with open(path, "wb") as f:
                    f.write(data)
                if not key.startswith("_"):
                    kw[key] = path
        kw["out"] = out if out is not None else os.path.join(work, "out")
        kw.setdefault("quiet", True)
        fmu = kw.pop("fmu")
        try:
            result = _run(fmu, **kw)
            summary = result.summary
        except Exception as e:  # a failed run still has its rows
            from ._run import RunFailed

            if isinstance(e, RunFailed):
                summary = e.run.summary
            else:
                raise
        return _rows(settings, summary)
    finally:
        shutil.rmtree(work, ignore_errors=True)


def _ship(settings: Dict[str, Any]) -> Dict[str, tuple]:
    """The files a job needs on another machine, as (file name, bytes):
    the FMU, its config (given, or the .toml beside the FMU) and a
    different model FMU or an initial policy when given."""
    files = {}
    fmu = Path(settings["fmu"])
    files["fmu"] = (fmu.name, fmu.read_bytes())
    config = settings.get("config")
    if config is None:
        beside = fmu.with_suffix(".toml")
        if beside.is_file():
            # Same stem as the FMU: found beside it on the worker, as here.
            files["_beside"] = (beside.name, beside.read_bytes())
    else:
        files["config"] = ("config-" + Path(config).name, Path(config).read_bytes())
    for key in ("model", "init_policy"):
        if settings.get(key) is not None:
            p = Path(settings[key])
            files[key] = (f"{key}-{p.name}", p.read_bytes())
    return files


class _Progress:
    def __init__(self, total: int, enabled: bool):
        self.total, self.done, self.enabled = total, 0, enabled
        self.bar = None
        if enabled:
            try:
                from tqdm.auto import tqdm

                self.bar = tqdm(total=total, unit="job")
            except ImportError:
                self.bar = None
        self._show()

    def _show(self):
        if self.enabled and self.bar is None:
            sys.stderr.write(f"\rsweep: {self.done}/{self.total} jobs")
            if self.done >= self.total:
                sys.stderr.write("\n")
            sys.stderr.flush()

    def step(self):
        self.done += 1
        if self.bar is not None:
            self.bar.update(1)
            if self.done >= self.total:
                self.bar.close()
        self._show()


def _table(rows: List[Dict[str, Any]], keys: List[str]) -> np.ndarray:
    fields = []
    for k in keys:
        values = [r.get(k) for r in rows]
        if all(isinstance(v, (bool, np.bool_)) for v in values):
            dt = np.dtype(np.bool_)
        elif all(isinstance(v, (int, np.integer)) and not isinstance(v, bool) for v in values):
            dt = np.dtype(np.int64)
        elif all(isinstance(v, (int, float, np.number)) and not isinstance(v, bool) for v in values):
            dt = np.dtype(np.float64)
        elif all(isinstance(v, (str, os.PathLike)) for v in values):
            width = max([len(str(v)) for v in values] + [1])
            dt = np.dtype(f"U{width}")
        else:
            dt = np.dtype(object)
        fields.append((k, dt))
    fields += [(name, np.dtype(t)) for name, t in RESULTS if name not in keys]
    table = np.empty(len(rows), dtype=fields)
    for i, r in enumerate(rows):
        table[i] = tuple(
            (str(r.get(name)) if table.dtype[name].kind == "U" else r.get(name))
            for name, _ in fields
        )
    return table


def sweep(
    jobs: Union[Mapping[str, Sequence[Any]], Iterable[Mapping[str, Any]]],
    backend: str = "local",
    *,
    address: Optional[str] = None,
    workers: Optional[int] = None,
    progress: bool = True,
    out: Optional[Union[str, os.PathLike]] = None,
    **common: Any,
) -> np.ndarray:
    """Runs every job and gathers the results into one table.

    ``jobs`` is a grid (``{"fmu": [a, b], "lr": [0.1, 0.05]}``: every
    combination) or a list of settings dicts; each job is
    ``qimpc.run(**common, **job)`` with its own output folder (under
    ``out`` as ``job-<i>/``, or a temporary one removed afterwards). Every
    job needs ``fmu`` (in the job or in ``common``).

    ``backend="local"`` runs the jobs one after the other in this process
    (each runs its seeds in parallel). ``backend="ray"`` submits each job
    as a Ray task (one CPU each): ``ray.init(address=address,
    num_cpus=workers)`` unless Ray is already initialised; the FMUs (and
    configs) are shipped to the workers as bytes, so they need not exist
    there. Both give the same numbers for the same jobs.

    Returns a numpy structured array: one row per job and seed, the job's
    settings as columns, then ``seed``, ``j_cl``, ``final_error``,
    ``bound_violations``, ``time_outside_comfort`` (NaN without comfort
    bands), ``steps_completed``, ``wall_seconds``, ``failed``. A job whose
    settings are bad raises its ValueError.
    """
    settings = [{**common, **job} for job in _jobs(jobs)]
    for i, s in enumerate(settings):
        if "fmu" not in s:
            raise ValueError(f"job {i}: no fmu: give fmu= in the grid or as a keyword")
        s["fmu"] = str(s["fmu"])
    keys: List[str] = []
    for s in settings:
        for k in s:
            if k not in keys:
                keys.append(k)
    outs = [None if out is None else os.path.join(os.fspath(out), f"job-{i}") for i in range(len(settings))]
    bar = _Progress(len(settings), progress)
    rows: List[Dict[str, Any]] = []
    if backend == "local":
        for s, o in zip(settings, outs):
            rows += _run_job(s, None, o)
            bar.step()
    elif backend == "ray":
        try:
            import ray
        except ImportError as e:
            raise ImportError("backend='ray' needs ray: pip install 'ray>=2.9'") from e
        if not ray.is_initialized():
            ray.init(address=address, num_cpus=workers, include_dashboard=False,
                     log_to_driver=False)
        task = ray.remote(num_cpus=1)(_run_job)
        shipped: Dict[str, Any] = {}
        refs = []
        for s, o in zip(settings, outs):
            key = repr(sorted((k, str(s.get(k))) for k in ("fmu", "config", "model", "init_policy")))
            if key not in shipped:
                shipped[key] = ray.put(_ship(s))
            refs.append(task.remote(s, shipped[key], o))
        index = {ref: i for i, ref in enumerate(refs)}
        results: List[Optional[List[Dict[str, Any]]]] = [None] * len(refs)
        pending = list(refs)
        while pending:
            ready, pending = ray.wait(pending, num_returns=1)
            for ref in ready:
                results[index[ref]] = ray.get(ref)
                bar.step()
        for r in results:
            rows += r or []
    else:
        raise ValueError(f"backend: `{backend}` is not one of local, ray")
    return _table(rows, keys)
