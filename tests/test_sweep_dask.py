"""seqcvx.sweep on a two-worker Dask LocalCluster (worker processes): the serial rows, bit for bit, and
nothing lost when a worker is killed."""

from __future__ import annotations

import functools
import math

import pytest

from seqcvx.sweeps.sweep import sweep
from seqcvx.sweeps.table import LOST

distributed = pytest.importorskip("distributed")
import dask  # noqa: E402
import sweep_builds  # noqa: E402
from sweep_builds import CAR, DURATIONS, N  # noqa: E402

#: A cluster of worker processes, and sweeps that kill them: 17 s in all.
pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def client():
    # One rerun after a worker dies, then KilledWorker: the two attempts the local processes make.  A dead
    # worker counts against every task it held, so each holds one at a time (not 2, the default's ceil(1.1)):
    # the point that always kills its worker must not take an innocent run down with it.
    config = {"distributed.scheduler.allowed-failures": 1, "distributed.scheduler.worker-saturation": 1.0}
    with dask.config.set(config), \
            distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) \
            as cluster, distributed.Client(cluster) as connected:
        yield connected


def test_dask_gives_the_serial_rows_bit_for_bit(client, serial_car):
    table = sweep(CAR, {"duration": DURATIONS}, executor=client, run_length=3, keep_results=True)
    assert table.executor == "Dask (2 workers)"
    assert table.outcomes() == serial_car.outcomes()
    assert [row.status for row in table][:2] == ["INFEASIBLE", "CONVERGED"]
    assert all(row.result is not None and row.result.problem.N == N for row in table)


def test_a_scheduler_address_connects_for_the_sweep(client, serial_car):
    table = sweep(CAR, {"duration": DURATIONS[:3]}, executor=client.scheduler.address, run_length=3)
    assert table.executor.startswith("Dask at tcp://")
    assert table.outcomes() == serial_car.outcomes()[:3]


def test_a_killed_dask_worker_has_its_points_rerun(client, tmp_path, serial_car):
    marker = tmp_path / "killed"
    build = functools.partial(sweep_builds.car_killing_its_worker, N=N, kill_at=10.0, marker=str(marker))
    table = sweep(build, {"duration": DURATIONS}, executor=client, run_length=3)
    assert marker.exists()
    assert table.outcomes() == serial_car.outcomes()


def test_a_point_that_kills_every_dask_worker_is_reported_lost(client, tmp_path):
    """KilledWorker after the rerun: the whole run (10, 11 s) is LOST, the other runs solved."""
    build = functools.partial(sweep_builds.car_killing_its_worker, N=N, kill_at=10.0,
                              marker=str(tmp_path / "killed"), always=True)
    table = sweep(build, {"duration": DURATIONS}, executor=client, run_length=3)
    assert [row.status for row in table] == ["INFEASIBLE", "CONVERGED", "CONVERGED", LOST, LOST,
                                             "CONVERGED", "CONVERGED"]
    for row in table.rows[3:5]:
        assert row.message.startswith("not solved: KilledWorker: ") and math.isnan(row.cost)
