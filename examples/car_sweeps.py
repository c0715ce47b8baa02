"""The electric car's sweeps in the README: least energy against trip time, with the shortest feasible
trip time found, and least energy against distance and mass.

Usage::

    python examples/car_sweeps.py [--out out/car_sweeps] [--nodes 100] [--workers 2]

1. Trip times from 6 to 20 s (``--trip-times 6 20 29``: start, stop, count) for 100 m.  The
   shortest ones are infeasible (the current limit caps the acceleration and the battery
   voltage the top speed); the bracket between the longest infeasible and the shortest
   solved trip time is then narrowed by sweeps of the 9 trip times evenly inside it
   (``--refinements`` of them, each shrinking it ten-fold).  Figure ``car_energy_vs_trip_time.png``: the front,
   the refined points included, the shortest feasible trip time found ringed.
2. Distances from 50 to 150 m (``--distances 50 150 11``) times masses 150, 250, 350 and 450 kg
   (``--masses``) in 10 s.  Figure ``car_energy_vs_distance_and_mass.png``: one line per mass.

Both sweeps also go to CSV (``car_energy_vs_trip_time.csv``, ``car_energy_vs_distance_and_mass.csv``).
Prints what each sweep found; exits 0 when no point raised or was lost.
"""

from __future__ import annotations

import argparse
import functools
import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")

import numpy as np  # noqa: E402

import seqcvx  # noqa: E402
from seqcvx.sweeps.table import ERROR, LOST, SweepTable  # noqa: E402

ENERGY = "energy e(T) [kJ]"


def bracket(rows) -> tuple[float | None, float]:
    """The longest unsolved trip time below the shortest solved one (None if there is none), and that one."""
    shortest = min(row.point["duration"] for row in rows if row.success)
    below = [row.point["duration"] for row in rows if not row.success and row.point["duration"] < shortest]
    return max(below, default=None), shortest


def refine_edge(build, table: SweepTable, *, rounds: int, executor) -> SweepTable:
    """The front of ``table`` with the edge of its solved trip times narrowed ``rounds`` times, ten-fold
    each time, by a sweep of the 9 trip times evenly inside the bracket; sorted by trip time."""
    rows = list(table)
    for _ in range(rounds):
        unsolved, shortest = bracket(rows)
        if unsolved is None:
            break
        rows += list(seqcvx.sweep(build, {"duration": np.linspace(unsolved, shortest, 11)[1:-1]},
                                  executor=executor))
    return SweepTable(sorted(rows, key=lambda row: row.point["duration"]), names=table.names,
                      executor=table.executor, wall_time=table.wall_time)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path("out/car_sweeps"), help="output directory")
    parser.add_argument("--nodes", type=int, default=100, help="intervals N of the car (default: %(default)d)")
    parser.add_argument("--workers", type=int, default=None, help="local processes (default: one per core)")
    parser.add_argument("--trip-times", type=float, nargs=3, default=[6.0, 20.0, 29],
                        metavar=("START", "STOP", "COUNT"))
    parser.add_argument("--refinements", type=int, default=2, help="sweeps that narrow the edge (default: 2)")
    parser.add_argument("--distances", type=float, nargs=3, default=[50.0, 150.0, 11],
                        metavar=("START", "STOP", "COUNT"))
    parser.add_argument("--masses", type=float, nargs="+", default=[150.0, 250.0, 350.0, 450.0])
    args = parser.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    build = functools.partial(seqcvx.electric_car, args.nodes)
    start, stop, count = args.trip_times

    coarse = seqcvx.sweep(build, {"duration": np.linspace(start, stop, int(count))}, executor=args.workers)
    front = refine_edge(build, coarse, rounds=args.refinements, executor=args.workers)
    unsolved, shortest = bracket(front)
    front.to_csv(args.out / "car_energy_vs_trip_time.csv")
    best = next(row for row in front if row.point["duration"] == shortest)
    figure = front.plot("duration", "cost", xlabel="trip time T [s]", ylabel=ENERGY,
                        title=f"Electric car, 100 m, N = {args.nodes}: least energy against trip time")
    if unsolved is not None:
        ax = figure.axes[0]
        ax.axvline(shortest, color="0.4", linestyle=":", linewidth=1.0)
        ax.text(0.3, 0.7, f"shortest feasible trip time found: {shortest:g} s\n({unsolved:g} s: not solved)",
                transform=ax.transAxes)
    figure.savefig(args.out / "car_energy_vs_trip_time.png", dpi=120)
    print(f"trip time: {len(coarse)} points from {start:g} to {stop:g} s, {coarse.status_counts()}; "
          f"{len(front) - len(coarse)} more near the edge")
    print(f"shortest feasible trip time found: {shortest:g} s ({best.cost:.3f} kJ); longest unsolved below it: "
          + ("none" if unsolved is None else
             f"{unsolved:g} s, {next(row.status for row in front if row.point['duration'] == unsolved)}"))

    distance_start, distance_stop, distance_count = args.distances
    grid = {"distance": np.linspace(distance_start, distance_stop, int(distance_count)), "M": args.masses}
    plane = seqcvx.sweep(build, grid, executor=args.workers)
    plane.to_csv(args.out / "car_energy_vs_distance_and_mass.csv")
    figure = plane.plot("distance", "cost", by="M", xlabel="distance [m]", ylabel=ENERGY,
                        title=f"Electric car in 10 s, N = {args.nodes}: least energy against distance and mass M [kg]")
    figure.savefig(args.out / "car_energy_vs_distance_and_mass.png", dpi=120)
    print(f"distance x mass: {len(plane)} points, {plane.status_counts()}")
    for mass in args.masses:
        solved = [row.point["distance"] for row in plane if row.point["M"] == mass and row.success]
        print(f"  M = {mass:g} kg: solved up to {max(solved, default=float('nan')):g} m")
    print(f"wrote {args.out}/car_energy_vs_trip_time.png, car_energy_vs_distance_and_mass.png and their CSVs")
    broken = [row for table in (front, plane) for row in table if row.status in (ERROR, LOST)]
    return 1 if broken else 0


if __name__ == "__main__":
    sys.exit(main())
