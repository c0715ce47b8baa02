"""The solver-comparison script ``examples/compare_solvers.py`` and its references (small N)."""

from __future__ import annotations

import csv
import importlib
import sys
from pathlib import Path

import numpy as np
import pytest

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
N = 20


def _load(name: str):
    """Import ``examples/<name>.py`` the way a user would: with ``examples/`` on ``sys.path``."""
    if str(EXAMPLES) not in sys.path:
        sys.path.insert(0, str(EXAMPLES))
    return importlib.import_module(name)


@pytest.fixture(scope="module")
def compare():
    return _load("compare_solvers")


def _rows(out: Path) -> list[dict[str, str]]:
    with (out / "results.csv").open(newline="") as handle:
        return list(csv.DictReader(handle))


def _check_files(out: Path, problems: tuple[str, ...], convergence: bool = True) -> None:
    for problem in problems:
        names = [f"trajectories_{problem}_N{N}.png"] + ([f"convergence_{problem}_N{N}.png"] if convergence else [])
        for name in names:
            path = out / name
            assert path.is_file() and path.stat().st_size > 0, name
            assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    text = (out / "results.md").read_text()
    assert text.startswith("Machine: ") and "cvxpy" in text and "clarabel" in text
    assert text.count("\n| ") >= 2  # header and at least one row


@pytest.mark.slow  # two solves and their four figures: 4 s (test_missing_reference_is_skipped runs the script)
def test_compare_clarabel_only(compare, tmp_path):
    """Without references (always available): one row per problem, all columns, figures."""
    code = compare.main(["--nodes", str(N), "--solvers", "clarabel", "--problems", "car", "van_der_pol",
                         "--references", "--out", str(tmp_path)])
    assert code == 0
    rows = _rows(tmp_path)
    assert list(rows[0]) == list(compare.COLUMNS)
    assert [(r["problem"], r["N"], r["method"]) for r in rows] == [
        ("car", str(N), "seqcvx/clarabel"), ("van_der_pol", str(N), "seqcvx/clarabel")]
    car, vdp = rows
    assert car["success"] == "True" and car["status"] == "CONVERGED"
    assert int(car["iterations"]) > 0 and float(car["wall_time_s"]) >= float(car["solver_time_s"]) > 0
    assert abs(float(car["x_T_minus_target"])) < 1e-6
    assert float(car["max_abs_i"]) >= 150.0 - 1e-6  # the bound is active at the nodes
    assert abs(float(car["cost_resim"]) - float(car["cost"])) < 1e-6
    assert vdp["x_T_minus_target"] == "nan" and vdp["max_abs_i"] == "nan"
    assert car["ratio_to_casadi"] == "nan"
    _check_files(tmp_path, ("car", "van_der_pol"))


@pytest.mark.slow  # two solves, two IPOPT references and their four figures: 4 s
def test_compare_with_casadi(compare, tmp_path):
    """CasADi + IPOPT on the same discretisation reaches seqcvx's optimum to 1e-6 (relative)."""
    code = compare.main(["--nodes", str(N), "--solvers", "clarabel", "--problems", "car", "van_der_pol",
                         "--references", "casadi", "--out", str(tmp_path)])
    assert code == 0
    rows = _rows(tmp_path)
    assert list(rows[0]) == list(compare.COLUMNS)
    keys = [(r["problem"], r["method"]) for r in rows]
    assert keys == [("car", "casadi"), ("car", "seqcvx/clarabel"),
                    ("van_der_pol", "casadi"), ("van_der_pol", "seqcvx/clarabel")]
    by = {(r["problem"], r["method"]): r for r in rows}
    for problem in ("car", "van_der_pol"):
        ref, ours = by[(problem, "casadi")], by[(problem, "seqcvx/clarabel")]
        assert ref["success"] == "True" and ours["success"] == "True"
        assert float(ours["cost"]) == pytest.approx(float(ref["cost"]), rel=1e-6)
        assert float(ref["cost_resim"]) == pytest.approx(float(ref["cost"]), rel=1e-6)
        assert float(ref["solve_only_s"]) <= float(ref["wall_time_s"])
        assert float(ours["ratio_to_casadi"]) == pytest.approx(
            float(ours["wall_time_s"]) / float(ref["wall_time_s"]))
        assert ref["ratio_to_casadi"] == "nan"
    assert abs(float(by[("car", "casadi")]["x_T_minus_target"])) < 1e-6
    _check_files(tmp_path, ("car", "van_der_pol"))


def test_casadi_flow_is_seqcvx_flow():
    """The CasADi one-interval function is the library's RK4 flow, bit for bit up to rounding."""
    import numpy as np

    from seqcvx.transcription.discretize import flow
    from seqcvx.transcription.flow_model import FlowModel

    references = _load("references")
    for kind in references.PROBLEMS:
        problem = references.make_problem(kind, N)
        F = references.casadi_flow(problem, kind)
        rng = np.random.default_rng(1)
        x = rng.normal(size=(5, problem.n_x)) * problem.x_scale
        u = rng.uniform(-1.0, 1.0, size=(5, problem.n_u))
        ours = flow(FlowModel(problem), x, u)[0]
        theirs = np.column_stack([np.asarray(F(xk, uk)).ravel() for xk, uk in zip(x, u, strict=True)]).T
        np.testing.assert_allclose(theirs, ours, rtol=1e-12, atol=1e-12 * problem.x_scale.max())


def test_missing_reference_is_skipped(compare, tmp_path, monkeypatch, capsys):
    """A reference that is not installed is skipped with a note, not a crash."""
    monkeypatch.setattr(compare.references, "have_gekko", lambda: False)
    code = compare.main(["--nodes", str(N), "--solvers", "clarabel", "--problems", "van_der_pol",
                         "--references", "gekko", "--out", str(tmp_path)])
    assert code == 0
    assert "gekko: not installed, skipped" in capsys.readouterr().out
    assert [r["method"] for r in _rows(tmp_path)] == ["seqcvx/clarabel"]
    assert "gekko: not installed" in (tmp_path / "results.md").read_text()


def test_gekko_reference_is_judged_by_the_same_simulator():
    """GEKKO's controls are re-simulated by the same seqcvx.simulate as every other row."""
    references = _load("references")
    result = references.gekko_car(N)
    assert result.success, result.message
    assert result.u.shape == (N, 1) and abs(result.u).max() <= 1.0 + 1e-9
    # Re-simulated by seqcvx.simulate: it reaches about 100 m, not exactly (different transcription).
    assert abs(result.simulation.x[-1, 2] - 100.0) < 1.0
    import seqcvx

    # The same simulator: equal to rounding (Newton shooting starts from GEKKO's nodes there).
    fresh = seqcvx.simulate(seqcvx.electric_car(N), result.u)
    np.testing.assert_allclose(fresh.x, result.simulation.x, rtol=1e-11, atol=1e-9)
