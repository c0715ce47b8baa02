"""The examples of issue 9 on a small scale: the keep-out unicycle, the rocket landing, the free gear ratio and the
car with its current limit between the nodes; each exits 0 only for a verified answer and prints what it claims."""

from __future__ import annotations

import importlib.util
import re
from pathlib import Path

import matplotlib

matplotlib.use("Agg")

import pytest  # noqa: E402

from seqcvx.models import ROCKET, elastica_effort  # noqa: E402

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
PNG = b"\x89PNG\r\n\x1a\n"


def _example(name: str):
    spec = importlib.util.spec_from_file_location(f"example_{name}", EXAMPLES / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _number(pattern: str, text: str) -> float:
    (match,) = re.findall(pattern, text)
    return float(match)


def _figures(directory: Path, *names: str) -> None:
    for name in names:
        assert (directory / name).read_bytes()[:8] == PNG, name


def test_unicycle_example_goes_around_the_zones_at_ipopts_optimum(tmp_path, capsys):
    assert _example("unicycle_keep_out").main(["--nodes", "40", "--substeps", "4", "--out", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    effort = _number(r"effort\s+= (\S+) rad\^2/s", out)
    from_line = _number(r"IPOPT from the straight line : effort (\S+)", out)
    from_answer = _number(r"IPOPT from seqcvx's answer   : effort (\S+)", out)
    assert effort == pytest.approx(from_line, rel=1e-6) and effort == pytest.approx(from_answer, rel=1e-6)
    assert effort > elastica_effort()  # the zones push the path off the obstacle-free elastica
    rows = re.findall(r"^  zone (\d) .* (below|above) .* (yes|no)$", out, flags=re.MULTILINE)
    assert rows == [("1", "below", "yes"), ("2", "above", "no")]  # weaves below zone 1, touching it
    assert "OK:" in out and "by IPOPT" in out
    _figures(tmp_path, "unicycle_keep_out.png")


@pytest.mark.slow  # the solve, its dense re-simulation and the figure: 4 s
def test_unicycle_example_between_nodes_keeps_out_in_continuous_time(tmp_path, capsys):
    module = _example("unicycle_keep_out")
    assert module.main(["--nodes", "20", "--between-nodes", "--out", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert "(at the nodes and between them)" in out and "no comparison with --between-nodes" in out
    # The zones are placed symmetrically: the path touches one of them (which one follows the iteration's path).
    (touched,) = re.findall(r"^  zone \d .*\s(\S+)\s+(\S+)\s+\S+\s+yes$", out, flags=re.MULTILINE)
    assert float(touched[1]) >= -1e-5  # [m], the least clearance on the dense re-simulation
    assert "OK:" in out


@pytest.mark.slow  # seqcvx and IPOPT at N = 50, and two figures: 6 s
def test_rocket_example_lands_on_ipopts_fuel_with_a_bang_bang_thrust(tmp_path, capsys):
    assert _example("rocket_landing").main(["--nodes", "50", "--substeps", "4", "--out", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    fuel, ipopt_fuel = _number(r"fuel\s+= (\S+) kg", out), _number(r"IPOPT\s+: fuel (\S+) kg", out)
    assert fuel == pytest.approx(ipopt_fuel, rel=1e-5)  # measured +9.5e-7
    T = _number(r"final time\s+= (\S+) s", out)
    assert T == pytest.approx(_number(r"final time (\S+) s \(", out), rel=2e-3)  # flat in T: 49.048 and 49.022 s
    arcs = re.findall(r"^\s+(\S+) to\s+(\S+) s: (lower bound|between|upper bound)", out, flags=re.MULTILINE)
    assert arcs[0][2] == "lower bound" and float(arcs[0][0]) == 0.0  # the nonconvex bound holds the thrust down
    assert arcs[-1][2] == "upper bound" and float(arcs[-1][1]) == pytest.approx(T, abs=1e-3)  # then full thrust
    assert float(arcs[0][1]) > 20.0  # for over 20 s (27.5 s measured)
    assert fuel < ROCKET["wet_mass"] - ROCKET["dry_mass"]
    assert "OK:" in out
    _figures(tmp_path, "rocket_landing.png", "rocket_thrust.png")


@pytest.mark.slow  # the free ratio, IPOPT's, and 3 fixed ratios: 5 s
def test_gear_ratio_example_finds_ipopts_ratio_and_the_saving(tmp_path, capsys):
    assert _example("gear_ratio").main(["--nodes", "30", "--sweep", "3", "--out", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    ratio, energy = _number(r"optimal K_r\s+= (\S+)", out), _number(r"energy e\(T\)\s+= (\S+) kJ", out)
    assert ratio == pytest.approx(_number(r"IPOPT\s+: K_r = (\S+),", out), rel=1e-5)
    assert energy == pytest.approx(_number(r"IPOPT .* e\(T\) = (\S+) kJ", out), rel=1e-7)
    seed = _number(r"with K_r = 10\s+= (\S+) kJ", out)
    assert _number(r"saving\s+= (\S+) kJ", out) == pytest.approx(seed - energy, abs=2e-6)
    sweep = re.findall(r"^\s+(\d+\.\d+)\s+(\S+)\s+(CONVERGED|INFEASIBLE)$", out, flags=re.MULTILINE)
    assert [float(K) for K, _, _ in sweep] == [5.0, 12.5, 20.0]
    assert all(float(e) > energy for _, e, status in sweep if status == "CONVERGED")
    assert "OK:" in out
    _figures(tmp_path, "gear_ratio.png")


@pytest.mark.slow  # the solve between the nodes, its checks and the figure: 4 s
def test_electric_car_example_between_nodes(tmp_path, capsys):
    assert _example("electric_car").main(["--nodes", "30", "--between-nodes", "--out", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert "|i| <= 150 A between the nodes too" in out
    assert _number(r"\|i\| at most (\S+) A between the nodes", out) <= 150.001
    _figures(tmp_path, "electric_car_optimum.png")


@pytest.mark.parametrize(("name", "argv"), [
    ("unicycle_keep_out", ["--nodes", "0"]),
    ("rocket_landing", ["--substeps", "3"]),
    ("gear_ratio", ["--bounds", "20", "5"]),
    ("gear_ratio", ["--sweep", "-1"]),
])
def test_bad_arguments_exit_2(tmp_path, capsys, name, argv):
    assert _example(name).main([*argv, "--out", str(tmp_path)]) == 2
    assert "must" in capsys.readouterr().err


@pytest.mark.parametrize(("name", "argv"), [
    ("unicycle_keep_out", ["--nodes", "10", "--substeps", "2"]),
    ("rocket_landing", ["--nodes", "10", "--substeps", "2"]),
    ("gear_ratio", ["--nodes", "10", "--sweep", "0"]),
])
def test_an_unfinished_solve_fails_the_example(tmp_path, capsys, monkeypatch, name, argv):
    """One iteration is not an answer: FAILED and exit 1 (without casadi: no reference is asked for)."""
    module = _example(name)
    solve = module.seqcvx.solve
    monkeypatch.setattr(module.seqcvx, "solve", lambda problem, **options: solve(problem, max_iterations=1, **options))
    monkeypatch.setattr(module.references, "have_casadi", lambda: False)
    assert module.main([*argv, "--out", str(tmp_path)]) == 1
    out = capsys.readouterr().out
    assert "FAILED: " in out and "casadi is not installed" in out
