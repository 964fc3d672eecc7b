"""Headless sweeps: points from a grid or at random, any Executor, results in point order."""

import multiprocessing
from concurrent.futures import ProcessPoolExecutor, ThreadPoolExecutor

import pytest

from rig_common.core.parameters import ParameterError
from rig_common.tools.sweep import grid_points, random_points, sweep
from wam_control.chapter2_experiment import CHAPTER2
from wam_control.chapter2_headless import sweep_point


def test_grid_and_random_points():
    pts = grid_points({"a": [1, 2], "b": [[1.0, 1.0], [2.0, 2.0], [3.0, 3.0]]})
    assert len(pts) == 6 and pts[0] == {"a": 1, "b": [1.0, 1.0]}
    r1 = random_points({"k1": (5.0, 10.0)}, 4, seed=3, like={"k1": (1.0, 1.0)})
    assert r1 == random_points({"k1": (5.0, 10.0)}, 4, seed=3, like={"k1": (1.0, 1.0)})
    assert all(5.0 <= p["k1"][0] <= 10.0 and p["k1"][0] == p["k1"][1] for p in r1)


def test_sweep_on_a_process_pool_matches_single_runs():
    points = [{"kr": [30.0, 30.0]}, {"kr": [60.0, 60.0]}]
    spawn = multiprocessing.get_context("spawn")  # no fork of this process's DDS threads
    with ProcessPoolExecutor(max_workers=2, mp_context=spawn) as ex:
        rows = sweep(CHAPTER2, points, 0.5, ex, progress=False)
    for point, row in zip(points, rows, strict=True):
        single = sweep_point(0.5, point)
        assert row["rms_error_after_10s_mm"] == single["rms_error_after_10s_mm"]
        assert row["kr"] == "[" + ", ".join(str(v) for v in point["kr"]) + "]"
    assert rows[0]["max_abs_torque_nm_2"] != rows[1]["max_abs_torque_nm_2"]


def test_a_bad_point_is_refused_before_anything_runs():
    with pytest.raises(ParameterError, match="kr"):
        sweep(CHAPTER2, [{"kr": [1.0, 1.0]}, {"kr": [1.0]}], 0.5, progress=False)


def test_a_thread_pool_is_refused():
    with ThreadPoolExecutor(max_workers=1) as ex, pytest.raises(ValueError, match="OpenBLAS"):
        sweep(CHAPTER2, [{"kr": [30.0, 30.0]}], 0.5, ex, progress=False)


@pytest.mark.timeout(240)
def test_rig_sweep_on_a_dask_cluster_equals_the_local_pool(tmp_path, capsys):
    """`rig sweep --scheduler ADDRESS` on a dask.distributed LocalCluster of two worker
    processes: the same rows, point by point, as the local process pool."""
    import csv

    from distributed import LocalCluster

    from rig_common.tools.sweep import main

    grid = ["--grid", "kr=[[30,30],[60,60]]", "--grid", "k1=[[2.5,2.0],[4.0,3.0]]"]
    common = ["chapter2", *grid, "--duration", "0.5"]
    with LocalCluster(
        n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None
    ) as cluster:
        assert main([*common, "--scheduler", cluster.scheduler_address,
                     "--output", str(tmp_path / "dask.csv")]) == 0  # fmt: skip
    assert main([*common, "--workers", "2", "--output", str(tmp_path / "local.csv")]) == 0

    def rows(name: str) -> list[dict[str, str]]:
        with open(tmp_path / name, newline="") as f:
            return list(csv.DictReader(f))

    distributed_rows, local_rows = rows("dask.csv"), rows("local.csv")
    assert len(distributed_rows) == 4 and distributed_rows == local_rows
