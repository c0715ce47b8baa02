"""The scaling benchmark ``examples/scaling.py`` runs and reports one verified row per N."""

import csv
import importlib.util
from pathlib import Path

import pytest

SCRIPT = Path(__file__).resolve().parents[1] / "examples" / "scaling.py"


@pytest.mark.slow  # a fresh interpreter per N, for its peak memory: 5 s
def test_scaling_script_writes_one_row_per_N(tmp_path):
    spec = importlib.util.spec_from_file_location("example_scaling", SCRIPT)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    assert module.main(["--nodes", "20", "40", "--out", str(tmp_path)]) == 0
    with (tmp_path / "scaling.csv").open(newline="") as handle:
        rows = list(csv.DictReader(handle))
    assert [int(r["N"]) for r in rows] == [20, 40]
    for row in rows:
        assert row["success"] == "True"
        assert 0 < float(row["solver_s"]) < float(row["wall_s"])
        assert float(row["peak_memory_mb"]) > 10.0
        assert int(row["iterations_to_1e-6"]) <= int(row["iterations"])
        assert 22.0 < float(row["energy_kJ"]) < 26.0  # the car's energy on a coarse grid
    assert (tmp_path / "scaling.png").stat().st_size > 0
    assert "| N |" in (tmp_path / "scaling.md").read_text()
