"""The ``seqcvx`` command line: summary, files, log, exit statuses and option errors."""

from __future__ import annotations

import dataclasses
import json
import re
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import seqcvx
from seqcvx.cli.main import main
from seqcvx.models.car import PARAMETER_UNITS, CarParameters

N = 40
PNG_MAGIC = b"\x89PNG\r\n\x1a\n"
ITERATION_LINE = re.compile(r"^\s*\d+\s+(?:-|\S+e[+-]\d+)\s")
ENERGY = re.compile(r"energy e\(T\)\s+= (\S+) kJ")


@pytest.fixture(scope="module")
def reference() -> seqcvx.Result:
    result = seqcvx.solve(seqcvx.electric_car(N))
    assert result.success, result.message
    return result


def _energy(out: str) -> float:
    (match,) = ENERGY.findall(out)
    return float(match)


def _iteration_lines(out: str) -> list[str]:
    return [line for line in out.splitlines() if ITERATION_LINE.match(line)]


def test_summary_reports_the_library_optimum(capsys, reference):
    assert main(["car", "--nodes", str(N)]) == 0
    captured = capsys.readouterr()
    assert _energy(captured.out) == pytest.approx(reference.cost, rel=1e-9)
    assert f"iterations                = {reference.iterations}\n" in captured.out
    assert "CONVERGED" in captured.out and "agrees with the nodes" in captured.out
    assert f"N = {N}, n_x = 4, n_u = 1, solver piqp (auto: the subproblems are QPs)\n" in captured.out
    i_max = float(np.max(np.abs(reference.simulation.x_fine[:, 0])))
    assert f"max |i| between nodes     = {i_max:.6f} A (limit 150 A" in captured.out
    assert captured.err == ""


def test_json_holds_the_result_and_the_log_has_one_line_per_iteration(capsys, tmp_path, reference):
    path = tmp_path / "car.json"
    assert main(["car", "--nodes", str(N), "--json", str(path)]) == 0
    out = capsys.readouterr().out
    data = json.loads(path.read_text())
    assert np.asarray(data["t"]).shape == (N + 1,)
    assert np.asarray(data["x"]).shape == (N + 1, 4)
    assert np.asarray(data["u"]).shape == (N, 1)
    assert np.asarray(data["simulation"]["node_error"]).shape == (N + 1, 4)
    assert len(data["simulation"]["terminal_error"]) == len(data["simulation"]["bound_violation"]) == 4
    assert data["cost"] == pytest.approx(_energy(out), rel=1e-9)
    assert data["cost"] == pytest.approx(reference.cost, rel=1e-9)
    np.testing.assert_allclose(data["u"], reference.u, rtol=0, atol=1e-12)
    assert data["status"] == "CONVERGED" and data["success"] is True
    assert data["message"] == seqcvx.Status.CONVERGED.message
    assert data["iterations"] == len(data["history"]) == reference.iterations
    assert set(data["history"][0]) == {field.name for field in dataclasses.fields(seqcvx.Iterate)}
    assert [h["iteration"] for h in data["history"]] == list(range(1, reference.iterations + 1))
    assert data["history"][0]["rho"] is None  # the first step's NaN, as strict JSON
    assert 0 < data["solver_time"] < data["solve_time"]
    assert data["problem"] == {"name": "electric car", "N": N, "grid": np.linspace(0.0, 1.0, N + 1).tolist(),
                               "horizon": 10.0, "free_final_time": False,
                               "state_names": ["i", "omega", "x", "e"], "state_units": ["A", "rad/s", "m", "kJ"],
                               "control_names": ["p"], "control_units": ["-"], "parameter_names": [],
                               "parameter_units": [], "parameter_bounds": [[], []], "path_names": [],
                               "between_nodes": False}
    assert data["final_time"] == 10.0 and data["parameters"] == {}
    bounds = data["constraints"]["bounds"]
    assert bounds["names"] == ["i", "omega", "x", "e"]
    assert bounds["between_nodes"] == pytest.approx(list(reference.simulation.bound_violation), rel=1e-9)
    assert bounds["nodes"][0] <= 1e-6 and bounds["nodes_time"][1:] == [None] * 3
    assert data["constraints"]["path"] == {"names": [], "nodes": [], "nodes_time": [], "between_nodes": [],
                                           "between_nodes_time": []}
    assert set(data["versions"]) == {"seqcvx", "numpy", "scipy", "cvxpy", "piqp", "clarabel", "osqp", "python"}
    assert data["versions"]["numpy"] == np.__version__
    assert data["inputs"]["nodes"] == N and data["inputs"]["parameters"]["M"] == 250.0

    assert len(_iteration_lines(out)) == len(data["history"])
    assert "status: CONVERGED" not in out  # the log's closing block gives way to the summary


@pytest.mark.slow  # a car solve and two figures drawn: 2.5 s (test_cli_solve draws --plot quickly)
def test_plots_are_png_files(capsys, tmp_path):
    solution, convergence = tmp_path / "car.png", tmp_path / "convergence.png"
    assert main(["car", "--nodes", "20", "--quiet", "--plot", str(solution),
                 "--plot-convergence", str(convergence)]) == 0
    for path in (solution, convergence):
        data = path.read_bytes()
        assert data[:8] == PNG_MAGIC and len(data) > 10_000


def test_quiet_prints_the_summary_only(capsys):
    assert main(["car", "--nodes", str(N), "--quiet"]) == 0
    quiet = capsys.readouterr().out.splitlines()
    assert main(["car", "--nodes", str(N)]) == 0
    loud = capsys.readouterr().out.splitlines()
    iterations = len(_iteration_lines("\n".join(loud)))
    assert _iteration_lines("\n".join(quiet)) == [] and iterations > 5
    assert len(loud) == len(quiet) + 2 + iterations + 1  # header, column titles, iterations, blank line
    assert quiet[0].startswith("Electric car: 100 m in 10 s")


def test_car_parameter_options_reach_the_model(capsys):
    assert main(["car", "--nodes", "30", "--verbose", "--M", "300", "--R-b", "0.06", "--distance", "90"]) == 0
    out = capsys.readouterr().out
    expected = seqcvx.solve(seqcvx.electric_car(30, distance=90.0, M=300.0, R_b=0.06))
    assert expected.success
    assert _energy(out) == pytest.approx(expected.cost, rel=1e-9)
    assert "M = 300 kg" in out and "R_b = 0.06 Ohm" in out and "K_r = 10," in out
    assert "Every state at T, re-simulated minus nodes: i " in out


def test_an_infeasible_car_exits_non_zero_with_a_one_line_reason(capsys):
    assert main(["car", "--duration", "3", "--nodes", "10", "--max-iterations", "40", "--quiet"]) == 1
    captured = capsys.readouterr()
    assert captured.err.startswith("seqcvx: INFEASIBLE: the problem appears infeasible")
    assert captured.err.count("\n") == 1
    assert "disagrees with the nodes" in captured.out


@pytest.mark.parametrize(("argv", "expected"), [
    (["car", "--M", "-1"], "argument --M: car parameter 'M' (mass) must be > 0 kg, got -1.0"),
    (["car", "--K-f", "-0.1"], "argument --K-f: car parameter 'K_f' (rolling friction coefficient) must be >= 0"),
    (["car", "--nodes", "0"], "argument --nodes: must be an integer >= 1, got 0"),
    (["car", "--nodes", "2.5"], "argument --nodes: expected an integer, got '2.5'"),
    (["car", "--duration", "inf"], "argument --duration: must be a finite positive number"),
    (["car", "--solver", "nope"], "argument --solver: invalid choice: 'nope'"),
    (["car", "--bogus"], "unrecognized arguments: --bogus"),
    (["car", "--quiet", "--verbose"], "argument -v/--verbose: not allowed with argument -q/--quiet"),
    (["car", "--plot", "/no/such/dir/car.png"], "argument --plot: directory '/no/such/dir' does not exist"),
    (["car", "--plot", "car.xyz"], "argument --plot: unknown figure format 'xyz'"),
    ([], "the following arguments are required: COMMAND"),
])
def test_bad_options_exit_2_naming_the_option(capsys, argv, expected):
    with pytest.raises(SystemExit) as exit_info:
        main(argv)
    assert exit_info.value.code == 2
    err = capsys.readouterr().err
    assert expected in err and "Traceback" not in err


@pytest.mark.filterwarnings("ignore:overflow encountered:RuntimeWarning")
def test_a_car_the_library_rejects_is_a_usage_error(capsys):
    """A tiny inductance makes the dynamics blow up: the library's DynamicsError, as an option error."""
    with pytest.raises(SystemExit) as exit_info:
        main(["car", "--nodes", "10", "--L-m", "1e-9"])
    assert exit_info.value.code == 2
    err = capsys.readouterr().err
    assert "seqcvx car: error: 'dynamics' returned -inf" in err and "simulating the initial guess" in err


def test_help_lists_every_car_parameter_with_its_unit_and_default(capsys):
    with pytest.raises(SystemExit) as exit_info:
        main(["car", "--help"])
    assert exit_info.value.code == 0
    out = " ".join(capsys.readouterr().out.split())  # undo argparse's line wrapping
    for item in dataclasses.fields(CarParameters):
        unit, meaning = PARAMETER_UNITS[item.name]
        option = "--" + item.name.replace("_", "-")
        assert f"{option} VALUE {meaning} [{unit}] (default: {item.default:g})" in out
    assert "--nodes N number of ZOH intervals (default: 100)" in out
    assert "--max-iterations K largest number of subproblems (default: 100)" in out


def test_python_m_seqcvx_help():
    run = subprocess.run([sys.executable, "-m", "seqcvx", "--help"], capture_output=True, text=True, timeout=60)
    assert run.returncode == 0, run.stderr
    assert run.stdout.startswith("usage: seqcvx") and "car" in run.stdout


def _installed_script() -> str:
    script = shutil.which("seqcvx", path=str(Path(sys.executable).parent))
    assert script is not None, "run `pip install -e .` to install the seqcvx console script"
    return script


def test_the_installed_console_script_lists_the_problems():
    """The entry point in pyproject.toml resolves (quick: ``list`` imports no cvxpy)."""
    run = subprocess.run([_installed_script(), "list"], capture_output=True, text=True, timeout=60)
    assert run.returncode == 0, run.stderr
    assert run.stdout.splitlines()[0].split()[0] == "electric_car"


@pytest.mark.slow  # a fresh interpreter importing cvxpy and solving the car: 2.2 s (the test above is quick)
def test_the_installed_console_script_solves_the_car(reference):
    run = subprocess.run([_installed_script(), "car", "--nodes", str(N), "--quiet"], capture_output=True, text=True,
                         timeout=120)
    assert run.returncode == 0, run.stderr
    assert _energy(run.stdout) == pytest.approx(reference.cost, rel=1e-9)


def test_a_closed_pipe_stops_the_command_quietly():
    """``python -m seqcvx car | head -1``: no traceback and no logging errors once the reader has gone."""
    process = subprocess.Popen([sys.executable, "-m", "seqcvx", "car", "--nodes", "30"],
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    first = process.stdout.readline()
    process.stdout.close()
    _, err = process.communicate(timeout=120)
    assert first.startswith(b"seqcvx: electric car")
    assert b"Traceback" not in err and b"Logging error" not in err
    assert process.returncode == 1


def test_transcription_options_reach_the_model(tmp_path):
    """--substeps and --complex-step build the same problem as the library's factory with those arguments."""
    out = tmp_path / "run.json"
    assert main(["car", "--nodes", "40", "--substeps", "12", "--complex-step", "-q", "--json", str(out)]) == 0
    data = json.loads(out.read_text())
    expected = seqcvx.solve(seqcvx.electric_car(40, substeps=12, analytic_jacobians=False))
    assert data["cost"] == pytest.approx(expected.cost, rel=1e-12)
    assert data["inputs"]["substeps"] == 12 and data["inputs"]["complex_step"] is True
    with pytest.raises(SystemExit) as info:
        main(["car", "--substeps", "3"])
    assert info.value.code == 2


def _ipopt(kind: str, nodes: int):
    """CasADi + IPOPT on the same transcription (examples/references.py)."""
    examples = str(Path(__file__).resolve().parents[1] / "examples")
    if examples not in sys.path:
        sys.path.insert(0, examples)
    import references

    reference = references.casadi_ipopt(kind, nodes)
    assert reference.success
    return reference


CURRENT_BETWEEN = re.compile(r"max \|i\| between nodes\s+= (\S+) A")


def test_between_nodes_keeps_the_limit_between_the_nodes(capsys, tmp_path, reference):
    path = tmp_path / "between.json"
    assert main(["car", "--nodes", str(N), "--between-nodes", "--quiet", "--json", str(path)]) == 0
    out = capsys.readouterr().out
    assert out.startswith(f"Electric car: 100 m in 10 s, |i| <= 150 A between the nodes too, N = {N}")
    data = json.loads(path.read_text())
    assert data["inputs"]["between_nodes"] is True and data["problem"]["between_nodes"] is True
    # Between the nodes within verify_tol (1e-6 of the 150 A scale), the largest current as the summary says.
    (largest,) = CURRENT_BETWEEN.findall(out)
    bounds = data["constraints"]["bounds"]
    assert float(largest) - 150.0 == pytest.approx(bounds["between_nodes"][0], abs=1e-6)
    assert bounds["between_nodes"][0] <= 1.5e-4 and 0.0 < bounds["between_nodes_time"][0] < 10.0
    # An excess the verification allows is said to be within its tolerance, not reported as a bare excess.
    line = next(text for text in out.splitlines() if "max |i| between nodes" in text)
    assert line.endswith("within the verification tolerance 0.00015 A)" if float(largest) > 150.0 else
                         f"margin {150.0 - float(largest):.3g} A)"), line
    # The energy: no less than IPOPT's with the limit at the RK4 substeps (a subset of seqcvx's points), within 0.1 %.
    substeps = _ipopt("car_between_nodes", N).cost
    assert substeps - 1e-7 <= data["cost"] <= substeps * 1.001
    # Without the option the limit is broken between the nodes (as `seqcvx car` alone reports it).
    assert reference.simulation.bound_violation[0] > 0.5


def test_gear_ratio_bounds_make_the_ratio_a_design_variable(capsys, tmp_path):
    path = tmp_path / "ratio.json"
    assert main(["car", "--nodes", str(N), "--gear-ratio-bounds", "5", "20", "--quiet", "--json", str(path)]) == 0
    out = capsys.readouterr().out
    data = json.loads(path.read_text())
    ipopt = _ipopt("car_gear_ratio", N)
    assert data["cost"] == pytest.approx(ipopt.cost, rel=1e-7) and _energy(out) == pytest.approx(data["cost"])
    assert data["parameters"]["K_r"] == pytest.approx(ipopt.parameters[0], rel=1e-5)
    assert f"gear ratio K_r            = {data['parameters']['K_r']:.6g} (free in [5, 20])" in out
    assert data["inputs"]["gear_ratio_bounds"] == [5.0, 20.0]
    assert data["problem"]["parameter_names"] == ["K_r"] and data["problem"]["parameter_bounds"] == [[5.0], [20.0]]


@pytest.mark.parametrize(("argv", "expected"), [
    (["--gear-ratio-bounds", "20", "5"], "argument --gear-ratio-bounds: LOW must not exceed HIGH, got 20 5"),
    (["--gear-ratio-bounds", "12", "20"], "argument --gear-ratio-bounds: the guess --K-r 10 must lie in [12, 20]"),
    (["--gear-ratio-bounds", "5", "8", "--K-r", "9"],
     "argument --gear-ratio-bounds: the guess --K-r 9 must lie in [5, 8]"),
    (["--gear-ratio-bounds", "0", "20"], "argument --gear-ratio-bounds: must be a finite positive number, got '0'"),
    (["--gear-ratio-bounds", "5"], "argument --gear-ratio-bounds: expected 2 arguments"),
])
def test_bad_gear_ratio_bounds_exit_2(capsys, argv, expected):
    with pytest.raises(SystemExit) as exit_info:
        main(["car", "--nodes", "10", *argv])
    assert exit_info.value.code == 2
    err = capsys.readouterr().err
    assert expected in err and "Traceback" not in err


def test_car_saves_its_result_and_draws_a_path(capsys, tmp_path):
    saved, figure = tmp_path / "car.npz", tmp_path / "path.png"
    assert main(["car", "--nodes", "20", "-q", "--save", str(saved), "--plot-path", "x", "omega",
                 "--plot", str(figure)]) == 0
    energy = _energy(capsys.readouterr().out)
    result = seqcvx.load_result(saved)
    assert result.cost == pytest.approx(energy, rel=1e-9) and result.problem.name == "electric car"
    assert figure.read_bytes()[:8] == PNG_MAGIC
    assert main(["show", str(saved)]) == 0
    assert f"  cost                      = {energy:.10g}\n" in capsys.readouterr().out
    with pytest.raises(SystemExit) as exit_info:
        main(["car", "--nodes", "20", "--plot-path", "x", "v", "--plot", str(figure)])
    assert exit_info.value.code == 2
    assert "argument --plot-path: 'v' is not a state; the states are i, omega, x, e" in capsys.readouterr().err
