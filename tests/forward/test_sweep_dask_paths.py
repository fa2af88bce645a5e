"""The sweep on Dask beyond an in-process cluster: worker processes (which load the
native module themselves) give the table one process gives; without dask.distributed,
--scheduler says what to install."""

from __future__ import annotations

import sys

import pytest
from _hostile import run

from halfpipe_cli.errors import InputError
from halfpipe_cli.forward.sweep import sweep

AXES = ["radius=3:4:3", "v0=8,10"]


def test_worker_processes_give_the_same_table():
    distributed = pytest.importorskip("distributed")
    alone = sweep(grid_axes=AXES, workers=1)
    with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cluster:
        on_dask = sweep(grid_axes=AXES, scheduler=cluster.scheduler_address)
    assert on_dask.settings["workers"].startswith("dask at tcp://")
    assert on_dask.rows == alone.rows


def test_without_dask_distributed_the_scheduler_option_says_what_to_install(monkeypatch):
    monkeypatch.setitem(sys.modules, "distributed", None)   # import distributed fails
    with pytest.raises(InputError, match=r"needs dask\.distributed: pip install "
                       r"'halfpipe\[dask\]'"):
        sweep(grid_axes=AXES, scheduler="tcp://127.0.0.1:1")
    result = run("sweep", "--grid", "v0=8,9", "--scheduler", "tcp://127.0.0.1:1")
    result.assert_clean()
    assert result.code == 2 and "needs dask.distributed" in result.err, result.err
