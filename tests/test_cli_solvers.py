"""Which solvers ``--solver`` offers and :func:`seqcvx.solve` accepts: those that can take the subproblems'
class (a quadratic objective, linear constraints, and the cones the user's constraints add), no others."""

from __future__ import annotations

import cvxpy as cp
import pytest

import seqcvx
from seqcvx.backends import SOLVED, ConicProgram, available_solvers, choose_solver
from seqcvx.backends.cvxpy_backend import CvxpyBackend
from seqcvx.backends.selection import UNRELIABLE
from seqcvx.cli.main import build_parser, main
from seqcvx.models import double_integrator_energy


def _cone_problem() -> seqcvx.Problem:
    """x' = u to x(1) = 1 with a second-order cone on the first control (the optimum keeps clear of it)."""
    return seqcvx.Problem(lambda x, u: u.copy(), [0.0, 0.0], n_u=2, horizon=1.0, N=5,
                          objective=lambda X, U: cp.sum_squares(U),
                          constraints=lambda X, U: [X[-1] == 1.0, cp.norm(U[0]) <= 5.0])


@pytest.mark.parametrize("solver", available_solvers())
def test_every_solver_offered_for_a_qp_solves_one(solver):
    result = seqcvx.solve(seqcvx.double_integrator(8), solver=solver)
    assert result.success, result.message
    assert result.cost == pytest.approx(double_integrator_energy(N=8), rel=1e-5)


@pytest.mark.parametrize("solver", available_solvers(["soc"]))
def test_every_solver_offered_for_second_order_cones_solves_them(solver):
    result = seqcvx.solve(_cone_problem(), solver=solver)
    assert result.success, result.message
    assert result.cost == pytest.approx(10.0, rel=1e-5)  # u = (1, 1) for 1 s, |u_0| = sqrt(2) < 5


def test_the_offer_follows_the_cones():
    qp, soc, exp = available_solvers(), available_solvers(["soc"]), available_solvers(["exp", "soc"])
    assert qp[:4] == ["auto", "piqp", "clarabel", "osqp"]
    assert set(exp) == {"auto", "clarabel"} and set(exp) < set(soc) < set(qp)
    assert "highs" not in qp  # cvxpy's HiGHS takes QPs on paper, but fails on the subproblems
    assert "scs" in soc and "scs" not in exp  # SCS through cvxpy: the cones the cvxpy back-end hands it
    assert "SCIPY" in cp.installed_solvers() and "scipy" not in qp  # a linear-programming solver, never


def _first_car_program() -> ConicProgram:
    """The program of the car's first subproblem at N = 100, as a cvxpy solver receives it."""
    programs = []
    original = CvxpyBackend.solve

    def record(self, program, **options):
        programs.append(program)
        return original(self, program, **options)

    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(CvxpyBackend, "solve", record)
        seqcvx.solve(seqcvx.electric_car(100), solver="scs", max_iterations=1)
    return programs[0]


@pytest.mark.skipif("HIGHS" not in cp.installed_solvers(), reason="cvxpy's HiGHS is not installed")
def test_highs_still_fails_on_the_subproblems_it_is_refused_for():
    """The measured reason HiGHS is not offered: on the car's first subproblem its QP solver fails where
    Clarabel (through the same cvxpy code) solves it; if a HiGHS release mends it, this fails and HiGHS
    can be offered again."""
    program = _first_car_program()
    assert CvxpyBackend("clarabel").solve(program, accuracy=1e-8).status in SOLVED
    assert CvxpyBackend("highs").solve(program, accuracy=1e-8).status.startswith("error")
    with pytest.raises(seqcvx.SolverUnavailableError) as info:
        seqcvx.solve(seqcvx.double_integrator(4), solver="HiGHS")
    assert str(info.value) == (f"solver 'HiGHS' is not offered: {UNRELIABLE['highs']}; use one of "
                               f"{available_solvers()}.")


def test_a_solver_that_cannot_take_the_cones_is_refused_naming_those_that_can():
    with pytest.raises(seqcvx.SolverUnavailableError, match=r"solver 'scs' handles only soc cones besides linear "
                                                           r"constraints, but the constraints need \['exp'\] cones"):
        choose_solver("scs", ["exp"])
    with pytest.raises(seqcvx.SolverUnavailableError) as info:
        seqcvx.solve(seqcvx.double_integrator(4), solver="scipy")
    assert str(info.value) == (f"'solver' must be one of the installed solvers {available_solvers()} (those that "
                               "can solve these subproblems), got 'scipy'.")


def test_the_command_line_offers_the_same_solvers(capsys):
    parser = build_parser(["car", "solve"])
    for command in ("car", "solve"):
        (solver,) = [action for action in parser._subparsers._group_actions[0].choices[command]._actions
                     if "--solver" in action.option_strings]
        assert list(solver.choices) == available_solvers()
    with pytest.raises(SystemExit) as exit_info:
        main(["solve", "double_integrator", "--solver", "scipy"])
    assert exit_info.value.code == 2
    assert "argument --solver: invalid choice: 'scipy'" in capsys.readouterr().err
