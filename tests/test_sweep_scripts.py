"""The sweep scripts of examples/ on a small scale: the README's car sweeps and the benchmark of the targets."""

from __future__ import annotations

import csv
import importlib
import re
import sys
from pathlib import Path

import pytest

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"

#: The car sweeps solve 20 points, 7 of them infeasible (20 s on 2 cores); the benchmark starts a Dask cluster, local
#: processes and two serial runs in fresh interpreters (15 s).
pytestmark = pytest.mark.slow


def _load(name: str):
    if str(EXAMPLES) not in sys.path:
        sys.path.insert(0, str(EXAMPLES))
    return importlib.import_module(name)


def test_car_sweeps_find_the_edge_and_draw_both_figures(tmp_path, capsys):
    script = _load("car_sweeps")
    assert script.main(["--out", str(tmp_path), "--nodes", "20", "--workers", "2", "--trip-times", "6", "20", "5",
                        "--refinements", "1", "--distances", "50", "150", "3", "--masses", "150", "450"]) == 0
    out = capsys.readouterr().out
    for name in ("car_energy_vs_trip_time", "car_energy_vs_distance_and_mass"):
        assert (tmp_path / f"{name}.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    with (tmp_path / "car_energy_vs_trip_time.csv").open(newline="") as handle:
        front = list(csv.DictReader(handle))
    durations = [float(row["duration"]) for row in front]
    assert durations == sorted(durations) and len(front) == 5 + 9  # the coarse points and one refinement
    (shortest, unsolved) = map(float, re.search(r"found: (\S+) s .* below it: (\S+) s, INFEASIBLE", out).groups())
    solved = [float(row["duration"]) for row in front if row["success"] == "True"]
    assert shortest == min(solved) and unsolved < shortest
    assert shortest - unsolved == pytest.approx(3.5 / 10)  # (9.5 - 6) s narrowed ten-fold
    assert 7.5 < shortest < 8.0  # the car's edge is near 7.51 s at N = 100, a little later on 20 intervals
    assert "M = 450 kg: solved up to 100 m" in out


def test_the_benchmark_prints_every_target(capsys):
    pytest.importorskip("distributed")
    script = _load("sweep_benchmark")
    assert script.main(["--points", "4", "--nodes", "20", "--repeat", "1"]) == 0
    out = capsys.readouterr().out
    for number in range(1, 5):
        assert re.search(rf"^target {number}, .*: (met|NOT met)$", out, re.MULTILINE), number
    assert "rows identical on every executor and repeat (times aside): yes; points that raised or were lost: 0" in out
    assert re.search(r"^per-point overhead of dask: -?\d+\.\d ms$", out, re.MULTILINE)
