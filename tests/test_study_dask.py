"""The chunked runner gives the same numbers locally, on a process pool and on Dask."""

from __future__ import annotations

import pytest

from app.study.noise import NoiseConfig, run_study

CONFIG = NoiseConfig(sigmas=(0.0, 0.15, 0.3), pairs=((1.0, 1.0), (1.0, 2.0)), trajectories=30, seed=3,
                     chunk_size=8)


@pytest.fixture(scope="module")
def local_rows():
    return run_study(CONFIG, "local", progress=False).rows


@pytest.mark.parametrize("processes", [False, True])
def test_local_cluster_matches_local_run(local_rows, processes):
    distributed = pytest.importorskip("dask.distributed")
    with distributed.LocalCluster(n_workers=2 if processes else 1, threads_per_worker=1 if processes else 2,
                                  processes=processes, protocol="tcp://", host="127.0.0.1",
                                  dashboard_address=None) as cluster:
        assert cluster.scheduler_address.startswith("tcp://127.0.0.1:")
        rows = run_study(CONFIG, cluster.scheduler_address, progress=False).rows
    assert rows == local_rows
    assert any(r["quality_std"] > 0 for r in rows)  # noisy rows really are noisy


def test_process_pool_matches_local_run(local_rows):
    assert run_study(CONFIG, "processes", workers=2, progress=False).rows == local_rows
