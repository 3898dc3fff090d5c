"""qimpc.sweep: one table from many runs, the same on Ray as locally."""

import numpy as np
import pytest

import qimpc


def jobs(fmus):
    return qimpc.grid(fmu=[str(fmus / "room.fmu"), str(fmus / "tracking.fmu")], lr=[0.1, 0.05])


COMMON = dict(seeds=2, steps=3, horizon=3, iterations=1, warmup=1)


def test_local_sweep_gathers_every_job_and_seed(fmus, tmp_path):
    table = qimpc.sweep(jobs(fmus), progress=False, out=tmp_path, **COMMON)
    assert len(table) == 4 * 2
    for name in ("fmu", "lr", "seeds", "seed", "j_cl", "final_error", "bound_violations",
                 "time_outside_comfort", "wall_seconds", "failed"):
        assert name in table.dtype.names, name
    assert table["lr"].dtype == np.float64 and table["seed"].dtype == np.int64
    assert not table["failed"].any()
    # Each row is that job's run: the same J_cl as qimpc.run with its settings.
    run = qimpc.run(fmus / "tracking.fmu", lr=0.05, out=tmp_path / "one", quiet=True, **COMMON)
    rows = table[(table["fmu"] == str(fmus / "tracking.fmu")) & (table["lr"] == 0.05)]
    assert list(rows["seed"]) == [0, 1]
    assert list(rows["j_cl"]) == list(run.j_cl)
    # Room has comfort bands, tracking none (NaN).
    room = table[table["fmu"] == str(fmus / "room.fmu")]
    assert np.isfinite(room["time_outside_comfort"]).all()
    assert np.isnan(rows["time_outside_comfort"]).all()
    assert (tmp_path / "job-0" / "summary.json").is_file()


def test_bad_jobs_raise_before_running(fmus):
    with pytest.raises(ValueError, match="no fmu"):
        qimpc.sweep([{"lr": 0.1}], progress=False)
    with pytest.raises(ValueError, match="backend: `dask` is not one of local, ray"):
        qimpc.sweep(jobs(fmus), backend="dask", progress=False)
    with pytest.raises(ValueError, match="--lr: -1 is not a learning rate"):
        qimpc.sweep({"fmu": [fmus / "room.fmu"], "lr": [-1.0]}, progress=False)


def test_ray_sweep_equals_the_local_sweep(fmus, tmp_path):
    ray = pytest.importorskip("ray", reason="ray is not installed (the CI venv has it)")
    local = qimpc.sweep(jobs(fmus), progress=False, **COMMON)
    # The FMUs travel as bytes: the workers run copies in their own folders.
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    try:
        remote = qimpc.sweep(jobs(fmus), backend="ray", progress=False, **COMMON)
    finally:
        ray.shutdown()
    for name in ("fmu", "lr", "seed", "j_cl", "final_error", "bound_violations",
                 "time_outside_comfort", "steps_completed", "failed"):
        np.testing.assert_array_equal(remote[name], local[name], err_msg=name)
