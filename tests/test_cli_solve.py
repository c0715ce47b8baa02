"""``seqcvx solve TARGET`` and ``seqcvx show FILE`` end to end: a problem file of one's own, the
``module:function`` and ``file.py:function`` forms, ``--set``, the ready-made problems, the files written, and
each way of getting TARGET wrong (exit status 2 with a one-line reason)."""

from __future__ import annotations

import json
import re
import sys
import textwrap

import numpy as np
import pytest

import seqcvx
from seqcvx.cli.main import main
from seqcvx.models import double_integrator_energy, minimum_time

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"
COST = re.compile(r"^  cost\s+= (\S+)$", re.MULTILINE)
ITERATIONS = re.compile(r"^  iterations\s+= (\d+)$", re.MULTILINE)

#: A double integrator of one's own, written as a user would: x = (p, v), u = a, least control energy.
PROBLEM_FILE = '''
import cvxpy as cp
import numpy as np

import seqcvx


def problem(N=12, distance=1.0):
    """Rest to rest over `distance` in 1 s."""
    return seqcvx.Problem(
        lambda x, u: np.stack([x[..., 1], u[..., 0]], axis=-1), [0.0, 0.0], n_u=1, horizon=1.0, N=N,
        objective=lambda X, U: cp.sum_squares(U) / N,
        constraints=lambda X, U: [X[-1] == np.array([distance, 0.0])],
        state_names=["p", "v"], control_names=["a"], name="my double integrator")


def not_a_problem(N=3):
    return {"N": N}
'''


@pytest.fixture
def problem_file(tmp_path):
    path = tmp_path / "my_problem.py"
    path.write_text(PROBLEM_FILE)
    return path


def _cost(out: str) -> float:
    (match,) = COST.findall(out)
    return float(match)


def _usage_error(capsys, argv: list[str]) -> str:
    """Run ``argv``, which must fail as a usage error; the error line."""
    with pytest.raises(SystemExit) as exit_info:
        main(argv)
    assert exit_info.value.code == 2
    err = capsys.readouterr().err
    assert "Traceback" not in err
    return err.splitlines()[-1]


def test_a_file_is_solved_to_the_analytic_optimum(capsys, problem_file, tmp_path):
    path = tmp_path / "run.json"
    assert main(["solve", str(problem_file), "--json", str(path)]) == 0
    out = capsys.readouterr().out
    # sum(u^2) / N over N = 12 intervals of 1/12 s: the ZOH optimum in closed form.
    assert _cost(out) == pytest.approx(double_integrator_energy(1.0, 1.0, N=12), rel=1e-7)
    assert out.splitlines()[0] == "seqcvx: my double integrator, N = 12, n_x = 2, n_u = 1, solver piqp (auto: the " \
                                  "subproblems are QPs)"
    assert "my double integrator: N = 12, n_x = 2, n_u = 1, solver piqp\n" in out
    assert "status                    : CONVERGED" in out and "agrees with the nodes" in out
    data = json.loads(path.read_text())
    assert data["inputs"] == {"command": "solve", "target": str(problem_file), "set": [], "solver": "auto",
                              "max_iterations": 100}
    assert data["cost"] == pytest.approx(_cost(out), rel=1e-9) and data["problem"]["N"] == 12
    assert f"iterations                = {data['iterations']}\n" in out


def test_set_reaches_the_function_and_module_function_names_it(capsys, problem_file, monkeypatch):
    monkeypatch.chdir(problem_file.parent)
    monkeypatch.delitem(sys.modules, "my_problem", raising=False)
    assert main(["solve", "my_problem:problem", "--set", "N=8", "--set", "distance=2.5", "-q"]) == 0
    out = capsys.readouterr().out
    assert "my double integrator: N = 8," in out
    assert _cost(out) == pytest.approx(double_integrator_energy(2.5, 1.0, N=8), rel=1e-7)


def test_a_ready_made_problem_is_solved_by_name(capsys):
    assert main(["solve", "min_time_double_integrator", "--set", "N=10", "-q"]) == 0
    out = capsys.readouterr().out
    assert out.startswith("minimum-time double integrator: N = 10, n_x = 2, n_u = 1, solver piqp\n")
    assert _cost(out) == pytest.approx(minimum_time(), rel=1e-6)  # 2 s: bang-bang at |a| = 1 over 1 m
    final = re.search(r"final time                = ([0-9.]+) s \(free\)", out)
    assert final and float(final.group(1)) == pytest.approx(2.0, rel=1e-6)


def test_save_then_show_prints_the_same_summary_and_draws_it(capsys, problem_file, tmp_path):
    saved, figure, path = tmp_path / "run.npz", tmp_path / "run.png", tmp_path / "path.png"
    assert main(["solve", f"{problem_file}:problem", "--set", "N=6", "-q", "--save", str(saved)]) == 0
    solved = capsys.readouterr().out
    result = seqcvx.load_result(saved)
    assert result.problem.N == 6 and result.cost == pytest.approx(double_integrator_energy(N=6), rel=1e-7)
    assert main(["show", str(saved), "--plot", str(figure)]) == 0
    assert capsys.readouterr().out == solved
    assert main(["show", str(saved), "--plot-path", "p", "v", "--plot", str(path), "-v"]) == 0
    shown = capsys.readouterr().out
    assert shown.startswith(solved) and "Every state at T, re-simulated minus nodes: p " in shown
    for picture in (figure, path):
        assert picture.read_bytes()[:8] == PNG_MAGIC
    assert figure.read_bytes() != path.read_bytes()


def test_show_exits_1_for_a_saved_failure(capsys, problem_file, tmp_path):
    saved = tmp_path / "short.npz"
    assert main(["solve", str(problem_file), "--max-iterations", "1", "-q", "--save", str(saved)]) == 1
    solved = capsys.readouterr()
    assert solved.err.startswith("seqcvx: MAX_ITERATIONS: ")
    assert main(["show", str(saved)]) == 1
    shown = capsys.readouterr()
    assert shown.out == solved.out and shown.err == solved.err
    assert "(the last iterate's: not a solution)" in shown.out


def test_a_bare_file_without_problem_uses_its_only_function(capsys, tmp_path):
    path = tmp_path / "single.py"
    path.write_text("import seqcvx\nfrom seqcvx.models import double_integrator as imported\n\n\n"
                    "def mine(N=5):\n    return imported(N)\n")
    assert main(["solve", str(path), "-q"]) == 0
    assert _cost(capsys.readouterr().out) == pytest.approx(double_integrator_energy(N=5), rel=1e-7)


def test_solve_options_of_car_apply(capsys, problem_file, tmp_path):
    convergence = tmp_path / "convergence.png"
    assert main(["solve", str(problem_file), "--solver", "clarabel", "--plot-convergence", str(convergence),
                 "-v"]) == 0
    out = capsys.readouterr().out
    assert "solver clarabel\n" in out and "Time outside the convex solver" in out
    assert _cost(out) == pytest.approx(double_integrator_energy(N=12), rel=1e-6)
    assert convergence.read_bytes()[:8] == PNG_MAGIC


@pytest.mark.parametrize(("make", "argv", "expected"), [
    (lambda tmp: None, ["{tmp}/missing.py"], "seqcvx solve: error: no such file: '{tmp}/missing.py'"),
    (lambda tmp: (tmp / "broken.py").write_text("x = 1 +\n"), ["{tmp}/broken.py"],
     "seqcvx solve: error: cannot load '{tmp}/broken.py': SyntaxError: invalid syntax (broken.py, line 1)"),
    (lambda tmp: (tmp / "raises.py").write_text("\n\nraise RuntimeError('no data')\n"), ["{tmp}/raises.py"],
     "seqcvx solve: error: cannot load '{tmp}/raises.py': RuntimeError: no data ({tmp}/raises.py, line 3)"),
    (lambda tmp: (tmp / "two.py").write_text("def a():\n    pass\n\n\ndef b():\n    pass\n"), ["{tmp}/two.py"],
     "seqcvx solve: error: '{tmp}/two.py' has no function 'problem' and not exactly one function (its functions: "
     "a, b); name the function that returns the problem: {tmp}/two.py:FUNCTION"),
    (None, ["{file}:not_a_problem"],
     "seqcvx solve: error: not_a_problem() of {file} returned dict {{'N': 3}}, not a seqcvx.Problem"),
    (None, ["{file}:nothing"],
     "seqcvx solve: error: '{file}' has no function 'nothing' (its functions: problem, not_a_problem)"),
    (None, ["{file}", "--set", "nodes=3"],
     "seqcvx solve: error: argument --set: problem() of {file} has no parameter 'nodes'; its parameters: N=12, "
     "distance=1.0"),
    (None, ["{file}", "--set", "N"],
     "seqcvx solve: error: argument --set: expected NAME=VALUE with NAME a Python identifier, got 'N'"),
    (None, ["{file}", "--set", "N=abc"],
     "seqcvx solve: error: 'N' must be an integer >= 1, got 'abc'."),
    (None, ["{file}", "--plot-path", "p", "v"],
     "seqcvx solve: error: argument --plot-path: give the figure's file with --plot FILE"),
    (None, ["{file}", "--plot-path", "p", "x", "--plot", "{tmp}/x.png"],
     "seqcvx solve: error: argument --plot-path: 'x' is not a state; the states are p, v"),
    (None, ["{file}", "--save", "{tmp}/run.json"], "seqcvx solve: error: argument --save: must end in .npz"),
    (None, ["no_such_model"], "seqcvx solve: error: 'no_such_model' is not a Python file, FILE.py:FUNCTION, "
                              "MODULE:FUNCTION or a ready-made problem (electric_car, van_der_pol, "),
    (None, ["no_such_module_xyz:f"], "seqcvx solve: error: cannot import module 'no_such_module_xyz': "
                                     "ModuleNotFoundError: No module named 'no_such_module_xyz'"),
    (None, ["robot_arm", "--set", "M=3"], "seqcvx solve: error: argument --set: seqcvx.models.robot_arm() has no "
                                          "parameter 'M'; its parameters: N=100, *, horizon=(0.1, 10.0)"),
])
def test_a_wrong_target_is_a_usage_error(capsys, problem_file, tmp_path, make, argv, expected):
    if make is not None:
        make(tmp_path)
    words = [word.format(tmp=tmp_path, file=problem_file) for word in argv]
    error = _usage_error(capsys, ["solve", *words])
    assert error.startswith(expected.format(tmp=tmp_path, file=problem_file)), error


def test_show_of_a_missing_or_wrong_file_is_a_usage_error(capsys, problem_file, tmp_path):
    assert _usage_error(capsys, ["show", str(tmp_path / "none.npz")]) == \
        f"seqcvx show: error: no such file: '{tmp_path / 'none.npz'}'"
    assert _usage_error(capsys, ["show", str(problem_file)]) == \
        f"seqcvx show: error: '{problem_file}' is not a saved seqcvx result: not a .npz archive"
    other = tmp_path / "other.npz"
    np.savez(other, a=np.arange(3))
    assert _usage_error(capsys, ["show", str(other)]).startswith(
        f"seqcvx show: error: '{other}' is not a saved seqcvx result: ")


def test_a_cone_problem_refuses_a_qp_only_solver_naming_those_that_work(capsys, tmp_path):
    path = tmp_path / "cone.py"
    path.write_text(textwrap.dedent('''
        import cvxpy as cp
        import seqcvx


        def problem():
            return seqcvx.Problem(lambda x, u: u.copy(), [0.0, 0.0], n_u=2, horizon=1.0, N=5,
                                  objective=lambda X, U: cp.sum_squares(U),
                                  constraints=lambda X, U: [X[-1] == 1.0, cp.norm(U[0]) <= 5.0])
    '''))
    error = _usage_error(capsys, ["solve", str(path), "--solver", "osqp"])
    assert error == ("seqcvx solve: error: solver 'osqp' handles only linear constraints, but the constraints need "
                     f"['soc'] cones; use solver='clarabel' (the solvers that take them: "
                     f"{seqcvx.backends.available_solvers(['soc'])}).")
    assert main(["solve", str(path), "--solver", "clarabel", "-q"]) == 0


def test_refine_solves_on_meshes_until_the_tolerance(capsys, tmp_path):
    path = tmp_path / "refined.json"
    assert main(["solve", "min_time_double_integrator", "--set", "N=15", "--refine", "1e-6", "-q",
                 "--json", str(path)]) == 0
    out = capsys.readouterr().out
    meshes = re.findall(r"^mesh (\d+): N = (\d+), cost (\S+), estimate (\S+), (\d+) iterations, CONVERGED$", out,
                        re.MULTILINE)
    assert [(number, N) for number, N, *_ in meshes][:3] == [("1", "15"), ("2", "24"), ("3", "12")]
    assert float(meshes[0][2]) > 2.004 and float(meshes[1][2]) == pytest.approx(minimum_time(), rel=1e-9)
    assert "refinement: the estimate" in out and "is below the tolerance 1e-06 on mesh 2 (N = 24); coarsened" in out
    data = json.loads(path.read_text())
    assert data["inputs"]["refine"] == 1e-6 and data["problem"]["N"] == 4 and len(data["problem"]["grid"]) == 5
    assert _cost(out) == pytest.approx(2.0, rel=1e-9)


def test_refine_that_stops_short_exits_1(capsys):
    assert main(["solve", "min_time_double_integrator", "--set", "N=15", "--refine", "1e-6", "-q",
                 "--max-iterations", "3"]) == 1
    captured = capsys.readouterr()
    assert "mesh 1: N = 15" in captured.out and "MAX_ITERATIONS" in captured.err
    assert _usage_error(capsys, ["solve", "min_time_double_integrator", "--refine", "-1"]).endswith(
        "argument --refine: must be a finite positive number, got '-1'")
