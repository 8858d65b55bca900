"""The sweep engine (bslip_ros.sweep): back-ends agree, order is kept, files resume.

Toy task functions here; the map/energy sweeps on the real core are in test_figures.py.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from bslip_ros.sweep import engine_context, run_tasks, validate_scheduler, validate_workers
from bslip_ros.sweep.store import ResultsFile, ResumeMismatchError


def toy(task):
    """A deterministic floating-point task (a few ms of work)."""
    x, n = task
    v = np.linspace(0.0, x, 20000)
    for _ in range(n):
        v = np.sin(v) + 0.5 * np.cos(3 * v)
    return float(v.sum()), x


def fail_on_three(x):
    if x == 3:
        raise ValueError("three")
    return x


TASKS = [(0.1 * i, 3 + i % 4) for i in range(24)]


def test_serial_equals_processes_in_task_order():
    serial = run_tasks(toy, TASKS, workers=1, progress=False)
    parallel = run_tasks(toy, TASKS, workers=2, progress=False)
    assert serial == parallel
    assert [r[1] for r in serial] == [t[0] for t in TASKS]
    assert serial == [toy(t) for t in TASKS]


def test_on_result_sees_every_task_once():
    seen = {}
    out = run_tasks(toy, TASKS[:8], workers=2, progress=False,
                    on_result=lambda i, r: seen.setdefault(i, r))
    assert sorted(seen) == list(range(8))
    assert [seen[i] for i in range(8)] == out


def test_task_error_is_raised_in_caller():
    for workers in (1, 2):
        with pytest.raises(ValueError, match="three"):
            run_tasks(fail_on_three, range(6), workers=workers, progress=False)


def test_empty_and_bad_arguments():
    assert run_tasks(toy, [], progress=False) == []
    assert validate_workers(None) >= 1
    for bad in (0, -1, 1.5, True):
        with pytest.raises(ValueError, match="workers"):
            validate_workers(bad)
    assert validate_scheduler("local") == "local"
    assert validate_scheduler("tcp://127.0.0.1:8786") == "tcp://127.0.0.1:8786"
    with pytest.raises(ValueError, match="scheduler"):
        validate_scheduler("my-cluster")


def test_dependent_submission_through_engine_context():
    """submit/as_completed on a pool: a chain where each task needs the previous result."""
    with engine_context(workers=2) as engine:
        futures = [engine.submit(toy, t) for t in TASKS[:4]]
        done = [f.result() for f in engine.as_completed(futures)]
        nxt = engine.submit(toy, (max(d[1] for d in done), 2)).result()
    assert sorted(done) == sorted(toy(t) for t in TASKS[:4])
    assert nxt == toy((TASKS[3][0], 2))


@pytest.mark.slow
def test_dask_local_cluster_equals_serial():
    serial = run_tasks(toy, TASKS, workers=1, progress=False)
    dask = run_tasks(toy, TASKS, workers=2, scheduler="local", progress=False)
    assert dask == serial


@pytest.mark.slow
def test_dask_scheduler_address_equals_serial():
    """--scheduler tcp://host:port: connect to a running cluster (here one we start)."""
    import logging

    from distributed import LocalCluster

    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                      dashboard_address=":0", silence_logs=logging.ERROR) as cluster:
        address = cluster.scheduler_address
        assert address.startswith("tcp://")
        remote = run_tasks(toy, TASKS, scheduler=address, progress=False)
    assert remote == run_tasks(toy, TASKS, workers=1, progress=False)


COLS = [("i", int), ("x", float), ("ok", bool), ("status", str)]


def test_results_file_round_trip_and_resume(tmp_path):
    path = tmp_path / "sweep.csv"
    meta = {"kind": "toy", "step": 0.1}
    rows = [{"i": i, "x": v, "ok": i % 2 == 0, "status": "s"} for i, v in
            enumerate([0.1 + 0.2, math.pi, math.nan, math.inf, -math.inf, 1e-300])]
    store = ResultsFile(path, COLS, meta)
    assert store.open() == []
    store.append(rows[:3])
    store.append(rows[3:])
    store.close()
    # an interrupted write: half a line at the end
    with open(path, "a") as f:
        f.write("6,0.12")
    again = ResultsFile(path, COLS, meta).read_rows()
    assert len(again) == 6
    for a, b in zip(again, rows, strict=True):
        assert a["i"] == b["i"] and a["ok"] == b["ok"] and a["status"] == b["status"]
        assert a["x"] == b["x"] or (math.isnan(a["x"]) and math.isnan(b["x"]))
    # resume rewrites the file cleanly and appends after the kept rows
    store = ResultsFile(path, COLS, meta)
    kept = store.open(resume=True)
    assert len(kept) == 6
    store.append([{"i": 6, "x": 0.5, "ok": True, "status": "s"}])
    store.close()
    frame = np.genfromtxt(path, delimiter=",", names=True, skip_header=1, dtype=None,
                          encoding="utf-8")
    assert list(frame.dtype.names) == [c for c, _ in COLS]
    assert list(frame["i"]) == list(range(7))
    assert frame["x"][1] == math.pi and np.isinf(frame["x"][3])
    # a different sweep cannot be resumed into this file
    with pytest.raises(ResumeMismatchError, match="different sweep"):
        ResultsFile(path, COLS, {"kind": "toy", "step": 0.2}).open(resume=True)
