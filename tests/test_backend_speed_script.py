"""The back-end benchmark ``examples/backend_speed.py`` at a small N: one verified row per back-end."""

import csv
import importlib
import sys
from pathlib import Path

import pytest

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


@pytest.mark.slow  # a benchmark script on every back-end: 1.9 s
def test_backend_speed_script_writes_one_agreeing_row_per_back_end(tmp_path, capsys):
    if str(EXAMPLES) not in sys.path:
        sys.path.insert(0, str(EXAMPLES))
    script = importlib.import_module("backend_speed")
    assert script.main(["--nodes", "20", "--repeat", "1", "--out", str(tmp_path)]) == 0
    with (tmp_path / "backend_speed.csv").open(newline="") as handle:
        rows = {row["solver"]: row for row in csv.DictReader(handle)}
    assert list(rows) == ["piqp", "clarabel", "osqp"]
    for row in rows.values():
        assert int(row["N"]) == 20 and int(row["subproblems"]) >= 5
        assert int(row["objective_mismatches"]) == 0
        assert float(row["per_subproblem_ms"]) > 0 and float(row["solve_s"]) > float(row["convex_s"]) > 0
        assert float(row["cost"]) == pytest.approx(float(rows["clarabel"]["cost"]), rel=1e-6)
    assert float(rows["piqp"]["per_subproblem_vs_piqp"]) == 1.0
    # An interior-point method takes a handful of iterations per subproblem, ADMM many more.
    assert 3 <= float(rows["piqp"]["solver_iterations"]) <= 30
    assert float(rows["osqp"]["solver_iterations"]) > 2 * float(rows["piqp"]["solver_iterations"])
    out = capsys.readouterr().out
    assert out.startswith("load average ") and "x PIQP" in out
    assert "| 20 | osqp |" in (tmp_path / "backend_speed.md").read_text()
