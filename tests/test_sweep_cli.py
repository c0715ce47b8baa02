"""``seqcvx sweep car``: the rows of seqcvx.sweep as CSV, a figure, a progress bar, and its option errors."""

from __future__ import annotations

import csv
import functools

import pytest

import seqcvx
from seqcvx.cli.main import main

N = 30
PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


def _csv(path):
    with path.open(newline="") as handle:
        return list(csv.DictReader(handle))


def test_the_sweep_writes_the_library_rows_as_csv_and_a_figure(capsys, tmp_path):
    out = tmp_path / "sweep"  # made by the command
    assert main(["sweep", "car", "--duration", "3,8,10", "--distance", "100", "--nodes", str(N),
                 "--workers", "2", "--out", str(out)]) == 0
    captured = capsys.readouterr()
    expected = seqcvx.sweep(functools.partial(seqcvx.electric_car, N), {"distance": [100.0],
                            "duration": [3.0, 8.0, 10.0]}, executor="serial")
    rows = _csv(out / "sweep.csv")
    assert list(rows[0]) == list(expected.columns)
    assert [row["status"] for row in rows] == ["INFEASIBLE", "CONVERGED", "CONVERGED"]
    assert [float(row["cost"]) for row in rows] == expected.column("cost")  # bit for bit
    assert [row["iterations"] for row in rows] == [str(n) for n in expected.column("iterations")]
    assert (out / "sweep.png").read_bytes()[:8] == PNG_MAGIC
    lines = captured.out.splitlines()
    assert lines[0].split() == ["distance", "duration", "status", "energy", "[kJ]", "iterations", "wall", "[s]"]
    assert lines[2].split()[:4] == ["100", "8", "CONVERGED", f"{expected[1].cost:.6f}"]
    assert lines[4].startswith("3 points in ") and "(2 local processes): 1 INFEASIBLE, 2 CONVERGED; " in lines[4]
    assert f"; {expected.total_iterations} iterations in all" in lines[4]
    assert lines[5] == "smallest duration solved: 8 s (next, 3 s: INFEASIBLE)"
    assert lines[6] == f"wrote {out / 'sweep.csv'} and {out / 'sweep.png'}"
    assert captured.err.splitlines()[-1].startswith("sweep [" + "#" * 30 + "] 3/3 points, 1 not solved, ")


def test_quiet_prints_the_summary_only_and_a_range_is_start_stop_count(capsys, tmp_path):
    assert main(["sweep", "car", "--M", "200:300:3", "--nodes", str(N), "--workers", "1", "--quiet",
                 "--no-warm-start", "--out", str(tmp_path)]) == 0
    captured = capsys.readouterr()
    assert captured.err == ""
    assert captured.out.splitlines()[0].startswith("3 points in ") and "(serial): 3 CONVERGED" in captured.out
    rows = _csv(tmp_path / "sweep.csv")
    assert [float(row["M"]) for row in rows] == [200.0, 250.0, 300.0]
    assert [row["warm_start_from"] for row in rows] == ["", "", ""]
    heavier = seqcvx.solve(seqcvx.electric_car(N, M=300.0))
    assert float(rows[2]["cost"]) == heavier.cost


def test_a_sweep_with_no_point_solved_exits_1(capsys, tmp_path):
    assert main(["sweep", "car", "--duration", "3", "--nodes", "10", "--max-iterations", "40", "--workers", "1",
                 "-q", "--out", str(tmp_path)]) == 1
    assert capsys.readouterr().err == "seqcvx: no point of the 1 was solved\n"
    assert _csv(tmp_path / "sweep.csv")[0]["status"] == "INFEASIBLE"


@pytest.mark.parametrize(("argv", "expected"), [
    (["--duration", "6:20"], "argument --duration: a range is start:stop:count, got '6:20'"),
    (["--duration", "6:20:0"], "argument --duration: the count of '6:20:0' must be an integer >= 1, got 0"),
    (["--duration", "6:20:x"], "argument --duration: expected an integer, got 'x'"),
    (["--duration", "5,-1"], "argument --duration: must be a finite positive number, got '-1'"),
    (["--M", "0,250"], "argument --M: car parameter 'M' (mass) must be > 0 kg, got 0.0"),
    (["--duration", "10", "--workers", "0"], "argument --workers: must be an integer >= 1, got 0"),
    (["--duration", "10", "--workers", "2", "--scheduler", "tcp://127.0.0.1:1"],
     "argument --scheduler: not allowed with argument --workers"),
    (["--nodes", "20"], "give the values to sweep of at least one input, e.g. --duration 6:20:29"),
])
def test_bad_sweep_options_exit_2_naming_the_option(capsys, argv, expected):
    with pytest.raises(SystemExit) as info:
        main(["sweep", "car", *argv])
    assert info.value.code == 2
    err = capsys.readouterr().err
    assert expected in err and "Traceback" not in err


def test_help_gives_the_library_defaults(capsys):
    with pytest.raises(SystemExit):
        main(["sweep", "car", "--help"])
    out = " ".join(capsys.readouterr().out.split())
    assert "--duration VALUES time to cover it, T [s] (default: 10); one value, a list a,b,c or a range " \
           "start:stop:count" in out
    assert "--M VALUES mass [kg] (default: 250)" in out
    assert f"--run-length K most points per run of neighbours, one task of a worker (default: " \
           f"{seqcvx.sweeps.sweep.DEFAULT_RUN_LENGTH})" in out
    assert "--nodes N number of ZOH intervals (default: 100)" in out


def test_a_scheduler_that_cannot_be_reached_exits_1(capsys, tmp_path):
    dask = pytest.importorskip("dask")
    pytest.importorskip("distributed")
    with dask.config.set({"distributed.comm.timeouts.connect": "1s"}):
        assert main(["sweep", "car", "--duration", "10", "--scheduler", "tcp://127.0.0.1:1", "-q",
                     "--out", str(tmp_path)]) == 1
    err = capsys.readouterr().err
    assert err.startswith("seqcvx: cannot run the sweep on tcp://127.0.0.1:1: Timed out trying to connect")
