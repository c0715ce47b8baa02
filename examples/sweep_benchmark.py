"""The targets of sweeps at scale: speed-up over serial on local processes and on Dask, Dask's
per-point overhead, and the iterations that warm starts save.

Usage::

    python examples/sweep_benchmark.py [--points 32] [--nodes 100] [--workers 2] [--repeat 3] [--no-dask]

The sweep: the electric car at ``--nodes`` intervals over ``--points`` trip times from 6 to
20 s (the shortest ones infeasible), warm-started, in runs of ``seqcvx.sweeps.sweep.DEFAULT_RUN_LENGTH``.
Each repeat runs it serially (in a fresh process, away from the threads of the Dask scheduler
that this one hosts), on ``--workers`` local processes and on a Dask ``LocalCluster`` of as
many worker processes (one thread each; the cluster is started, and its workers import seqcvx,
before any timing), one after the other; the times are those of each whole ``seqcvx.sweep``
call, as it measures them (``SweepTable.wall_time``).

- speed-up: serial time / parallel time, the median of the repeats' ratios (targets: >= 1.8 on
  2 local processes, >= 1.7 on Dask);
- per-point overhead of an executor: (workers x sweep time - sum of the points' own build and
  solve times, measured in the workers) / points: what a worker slot spends on anything but
  solving (dispatch, pickling, transfer, waiting at the end); target <= 50 ms for Dask;
- warm starts: total iterations of the sweep with warm starts against every point cold
  (iteration counts are deterministic); target: fewer.

Prints the machine's load, the times, one ``target`` line per target, and whether every
executor gave the same rows (apart from the times).  Exits 0 when they did and no point was
lost or raised, whatever the speed (which depends on the machine); 1 otherwise.
"""

from __future__ import annotations

import argparse
import functools
import importlib
import json
import os
import statistics
import subprocess
import sys

import numpy as np

import seqcvx
from seqcvx.sweeps.table import ERROR, LOST, SweepTable

TARGETS = {"local": 1.8, "dask": 1.7, "dask_overhead_ms": 50.0}


def overhead_ms(table: SweepTable, workers: int) -> float:
    """Per-point overhead [ms]: (workers x sweep wall time - sum of the points' own times) / points."""
    return 1e3 * (workers * table.wall_time - sum(row.wall_time for row in table)) / len(table)


def _line(name: str, value: float, target: float, unit: str, at_least: bool) -> str:
    met = value >= target if at_least else value <= target
    sign = ">=" if at_least else "<="
    return f"target {name}: {value:.3g}{unit} ({sign} {target:g}{unit}): {'met' if met else 'NOT met'}"


def _load() -> str:
    return "load average {:.2f} {:.2f} {:.2f} (1, 5, 15 min)".format(*os.getloadavg())


def summary(table: SweepTable, workers: int) -> dict:
    """What the benchmark keeps of one sweep (JSON-ready, to come back from the serial runs' processes)."""
    return {"wall_time": table.wall_time, "outcomes": table.outcomes(), "iterations": table.total_iterations,
            "overhead_ms": overhead_ms(table, workers), "statuses": table.status_counts(),
            "broken": sum(row.status in (ERROR, LOST) for row in table)}


def serial_sweep(args: argparse.Namespace, *, warm_start: bool = True) -> dict:
    """The serial sweep in a fresh process: none of the Dask scheduler's threads, which this process hosts,
    competes with it for the interpreter."""
    command = [sys.executable, __file__, "--serial-child", "--points", str(args.points), "--nodes", str(args.nodes)]
    done = subprocess.run(command + ([] if warm_start else ["--cold"]), capture_output=True, text=True, check=True)
    return json.loads(done.stdout.splitlines()[-1])


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--points", type=int, default=32, help="trip times from 6 to 20 s (default: %(default)d)")
    parser.add_argument("--nodes", type=int, default=100, help="intervals N of the car (default: %(default)d)")
    parser.add_argument("--workers", type=int, default=2, help="local processes and Dask workers (default: 2)")
    parser.add_argument("--repeat", type=int, default=3, help="timed repeats, medians reported (default: 3)")
    parser.add_argument("--no-dask", action="store_true", help="leave Dask out")
    parser.add_argument("--serial-child", action="store_true", help=argparse.SUPPRESS)
    parser.add_argument("--cold", action="store_true", help=argparse.SUPPRESS)
    args = parser.parse_args(argv)

    build = functools.partial(seqcvx.electric_car, args.nodes)
    grid = {"duration": np.linspace(6.0, 20.0, args.points)}
    if args.serial_child:
        print(json.dumps(summary(seqcvx.sweep(build, grid, executor="serial", warm_start=not args.cold), 1)))
        return 0
    print(f"{args.points} car points at N = {args.nodes}, trip times 6 to 20 s, {args.workers} workers; "
          f"{os.cpu_count()} cores, {_load()}", flush=True)

    executors: dict[str, object] = {"local": args.workers}
    cluster = client = None
    if not args.no_dask:
        from distributed import Client, LocalCluster

        cluster = LocalCluster(n_workers=args.workers, threads_per_worker=1, processes=True, dashboard_address=None)
        client = Client(cluster)
        client.run(importlib.import_module, "seqcvx.sweeps.sweep")  # on every worker, before the timing
        executors["dask"] = client
        # With the client's threads running, local workers start from a forkserver that imports seqcvx
        # once (forking a threaded process is unsafe): start it before the timing too.
        seqcvx.sweep(build, {"duration": [10.0]}, executor=args.workers)
    try:
        runs: dict[str, list[dict]] = {name: [] for name in ("serial", *executors)}
        for repeat in range(args.repeat):
            runs["serial"].append(serial_sweep(args))
            for name, executor in executors.items():
                runs[name].append(summary(seqcvx.sweep(build, grid, executor=executor), args.workers))
            times = ", ".join(f"{name} {done[-1]['wall_time']:.3f} s" for name, done in runs.items())
            print(f"  repeat {repeat + 1}: {times}", flush=True)
        cold = serial_sweep(args, warm_start=False)
    finally:
        if client is not None:
            client.close()
            cluster.close()

    time = {name: statistics.median(run["wall_time"] for run in done) for name, done in runs.items()}
    # Each repeat's own ratio, then their median: robust to a load that changes between repeats.
    speedup = {name: statistics.median(serial["wall_time"] / run["wall_time"]
                                       for serial, run in zip(runs["serial"], done, strict=True))
               for name, done in runs.items()}
    reference = runs["serial"][0]
    same = all(run["outcomes"] == reference["outcomes"] for done in runs.values() for run in done)
    broken = sum(run["broken"] for done in runs.values() for run in done)
    print(f"serial {time['serial']:.3f} s ({1e3 * time['serial'] / args.points:.1f} ms per point), "
          + ", ".join(f"{name} {time[name]:.3f} s" for name in executors) + f"; statuses {reference['statuses']}")
    fastest = {name: min(run["wall_time"] for run in done) for name, done in runs.items()}
    print("fastest of the repeats: " + ", ".join(f"{name} {fastest[name]:.3f} s" for name in runs)
          + "; speed-ups of the fastest: " + ", ".join(f"{name} {fastest['serial'] / fastest[name]:.2f}x"
                                                       for name in executors))
    overhead = {name: statistics.median(run["overhead_ms"] for run in runs[name]) for name in executors}
    for name, value in overhead.items():
        print(f"per-point overhead of {name}: {value:.1f} ms")
    print(_line(f"1, {args.workers} local processes, speed-up over serial", speedup["local"],
                TARGETS["local"], "x", at_least=True))
    if "dask" in time:
        print(_line(f"2, Dask LocalCluster of {args.workers} workers, speed-up over serial",
                    speedup["dask"], TARGETS["dask"], "x", at_least=True))
        print(_line("3, Dask per-point overhead", overhead["dask"], TARGETS["dask_overhead_ms"], " ms",
                    at_least=False))
    warm, cold_iterations = reference["iterations"], cold["iterations"]
    saving = 100.0 * (cold_iterations - warm) / cold_iterations
    print(f"target 4, warm starts: {warm} iterations against {cold_iterations} cold ({saving:.1f} % fewer; "
          f"serial wall {time['serial']:.3f} s against {cold['wall_time']:.3f} s cold): "
          f"{'met' if warm < cold_iterations else 'NOT met'}")
    print(f"rows identical on every executor and repeat (times aside): {'yes' if same else 'NO'}; "
          f"points that raised or were lost: {broken}; {_load()}")
    return 0 if same and not broken else 1


if __name__ == "__main__":
    sys.exit(main())
