"""Campaigns on Dask: a LocalCluster with 2 worker processes gives the local pool's runs, even when a
worker is SIGKILLed in the middle of a run (the scheduler re-runs its task elsewhere)."""

from __future__ import annotations

import os

import distributed  # noqa: F401 - a dev dependency: fail, never skip, without it
import pytest
from campaign_util import ATTITUDE, attitude_on_two_workers, read_rows, without

from uav_jsbsim.campaign import campaign_from_dict, run_campaign
from uav_jsbsim.campaign.executors import DaskExecutor, ExecutorError, make_executor
from uav_jsbsim.campaign.rows import TIMING_COLUMNS
from uav_jsbsim.campaign.worker import FAULT_ENV

#: Campaigns of real (short) flights in worker processes: end-to-end, so slow (still in CI). One worker of
#: the suite runs them all and tests/test_campaign_run.py, so that the local pool's reference campaign is
#: flown once for both Dask tests and that module.
pytestmark = [pytest.mark.slow, pytest.mark.xdist_group("campaign_pool")]

TIMING = (*TIMING_COLUMNS, "run_time_s")


def fly(folder, d, **kw):
    spec = campaign_from_dict(d, folder.parent / f"{folder.name}.toml")
    res = run_campaign(spec, folder, progress=False, **kw)
    return res, read_rows(folder / "runs.csv")


@pytest.fixture(scope="module")
def local(tmp_path_factory):
    """The runs of the local process pool (2 workers): what every Dask campaign must give back."""
    return attitude_on_two_workers(tmp_path_factory)[2]


def test_dask_local_cluster_matches_the_local_pool_even_with_a_killed_worker(tmp_path, monkeypatch, local):
    res, dask_rows = fly(tmp_path / "dask", ATTITUDE, executor="dask", workers=2)
    assert res.executor.startswith("Dask LocalCluster, 2 workers")
    assert without(dask_rows, TIMING) == without(local, TIMING)
    assert len({r["worker"] for r in dask_rows}) == 2  # both worker processes flew runs
    # A worker killed while it flies run 2: Dask re-runs the task; nothing lost, nothing twice.
    marker = tmp_path / "killed"
    monkeypatch.setenv(FAULT_ENV, f"kill:2:{marker}:0.05")
    res, killed = fly(tmp_path / "dask_killed", ATTITUDE, executor="dask", workers=2)
    killed_pid = int(marker.read_text())
    assert killed_pid != os.getpid()
    assert [int(r["run"]) for r in killed] == [0, 1, 2, 3]
    assert without(killed, TIMING) == without(local, TIMING)
    assert int(killed[2]["worker"].rsplit(":", 1)[1]) != killed_pid


def test_dask_options_that_do_not_go_together_are_refused():
    with pytest.raises(ExecutorError, match="--scheduler names a Dask scheduler"):
        make_executor("local", workers=2, scheduler="tcp://127.0.0.1:8786")
    with pytest.raises(ExecutorError, match="with --scheduler the cluster has its own workers"):
        DaskExecutor(workers=2, scheduler="tcp://127.0.0.1:8786")
    with pytest.raises(ExecutorError, match="cannot reach the Dask scheduler"):
        DaskExecutor(
            scheduler="tcp://127.0.0.1:9", connect_timeout_s=1.0
        ).start()  # nothing listens on the discard port


def test_campaign_on_an_existing_scheduler_by_address(tmp_path, local):
    from distributed import LocalCluster

    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cluster:
        res, rows = fly(tmp_path / "remote", ATTITUDE, executor="dask", scheduler=cluster.scheduler_address)
        assert res.executor.startswith(f"Dask scheduler {cluster.scheduler_address}, 2 workers")
        assert cluster.scheduler_address.startswith("tcp://")
        assert len(cluster.scheduler.workers) == 2  # the campaign left the cluster running
    assert without(rows, TIMING) == without(local, TIMING)
