"""Fixtures shared by the tests, and how the tests share the cores under pytest-xdist (``-n``).

Each xdist worker runs its numerical libraries (OpenBLAS, OpenMP) on one thread: the workers are the parallelism,
and two workers each running OpenBLAS on both cores of a 2-core machine oversubscribe it (the same files took
1.3-1.6 times longer, as the sweeps' worker processes did: ``seqcvx.sweeps.executors.WORKER_THREADS``).  Each test
module runs whole on one worker (``--dist loadscope``, pyproject.toml), so that its module-scoped fixtures and
cached solves are computed once.

The CasADi engine's generated C is not compiled during the tests (``SEQCVX_COMPILE=0``: the virtual machine
evaluates the same functions to rounding); ``test_evaluation_engines.py`` compiles into a folder of its own.
"""

from __future__ import annotations

import os

import pytest
from sweep_builds import CAR, DURATIONS
from threadpoolctl import threadpool_limits

from seqcvx.sweeps.sweep import sweep

os.environ.setdefault("SEQCVX_COMPILE", "0")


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
