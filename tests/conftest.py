"""Fixtures shared by the sweep tests (tests/test_sweep.py, tests/test_sweep_dask.py)."""

from __future__ import annotations

import pytest
from sweep_builds import CAR, DURATIONS

from seqcvx.sweeps.sweep import sweep


@pytest.fixture(scope="session")
def serial_car():
    """The car over DURATIONS in this process, in runs of 3, with the results: the rows every executor must give."""
    return sweep(CAR, {"duration": DURATIONS}, executor="serial", run_length=3, keep_results=True)
