"""Fixtures shared by the tests, and how the tests share the cores under pytest-xdist (``-n``).

Each xdist worker runs its numerical libraries (OpenBLAS, OpenMP) on one thread: the workers are the parallelism,
and two workers each running OpenBLAS on both cores of a 2-core machine oversubscribe it (the same files took
1.3-1.6 times longer, as the sweeps' worker processes did: ``seqcvx.sweeps.executors.WORKER_THREADS``).  The tests
that share an expensive fixture carry ``xdist_group`` marks, which ``--dist loadgroup`` (pyproject.toml) keeps on
one worker.
"""

from __future__ import annotations

import os

import pytest
from sweep_builds import CAR, DURATIONS
from threadpoolctl import threadpool_limits

from seqcvx.sweeps.sweep import sweep


@pytest.fixture(scope="session", autouse=True)
def one_thread_per_xdist_worker():
    """One thread for the numerical libraries of an xdist worker, for the whole session (nothing without ``-n``)."""
    if "PYTEST_XDIST_WORKER" not in os.environ:
        yield
        return
    with threadpool_limits(1):
        yield


@pytest.fixture(scope="session")
def serial_car():
    """The car over DURATIONS in this process, in runs of 3, with the results: the rows every executor must give."""
    return sweep(CAR, {"duration": DURATIONS}, executor="serial", run_length=3, keep_results=True)


def pytest_collection_modifyitems(items):
    """The tests that take ``serial_car`` share one xdist worker, which makes it once (tests/test_sweep_dask.py
    joins their group: its cluster too is started once)."""
    for item in items:
        if "serial_car" in item.fixturenames:
            item.add_marker(pytest.mark.xdist_group("sweeps"))
