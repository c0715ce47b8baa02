"""Any reasonable starting guess: 50 seeded random control sequences at N = 100, both back-ends."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import numpy as np
import pytest

import seqcvx

_SPEC = importlib.util.spec_from_file_location(
    "random_guesses", Path(__file__).resolve().parents[1] / "examples" / "random_guesses.py")
random_guesses = importlib.util.module_from_spec(_SPEC)
sys.modules["random_guesses"] = random_guesses  # dataclasses look their module up there
_SPEC.loader.exec_module(random_guesses)


def test_the_guesses_are_seeded_and_within_the_bounds():
    first = random_guesses.random_guesses(100, 50)
    again = random_guesses.random_guesses(100, 50)
    assert [kind for kind, _, _ in first].count("walk") == 25
    for (_, _, u), (_, _, v) in zip(first, again, strict=True):
        np.testing.assert_array_equal(u, v)
        assert u.shape == (100, 1) and np.all(np.abs(u) <= 1.0)
    # The walks are smooth, the uniform draws are not.
    roughness = {kind: np.mean([np.mean(np.abs(np.diff(u[:, 0]))) for k, _, u in first if k == kind])
                 for kind in ("uniform", "walk")}
    assert roughness["walk"] < 0.2 < 0.5 < roughness["uniform"]


@pytest.mark.slow  # 100 solves at N = 100: 15 s per back-end
@pytest.mark.parametrize("solver", ["clarabel", "osqp"])
def test_at_least_48_of_50_random_guesses_reach_the_optimum(solver):
    reference, outcomes = random_guesses.study(100, 50, solver, rtol=1e-5)
    assert reference == pytest.approx(22.8910716, rel=1e-6)
    reached = [o for o in outcomes if o.same_optimum]
    assert len(reached) >= 48, random_guesses.summary(solver, reference, outcomes, 0.0)
    # Whatever did not reach the optimum says so: no other run claims success.
    assert all(o.status != "CONVERGED" for o in outcomes if not o.same_optimum)
    assert all(o.iterations <= 100 for o in outcomes)


@pytest.mark.parametrize("solver", ["clarabel", "osqp"])
def test_results_are_bit_identical_on_repeat(solver):
    problem = seqcvx.electric_car(60)
    u = random_guesses.random_guesses(60, 1, seed=7)[0][2]
    first = seqcvx.solve(problem, solver=solver, initial_guess=u)
    second = seqcvx.solve(seqcvx.electric_car(60), solver=solver, initial_guess=u.copy())
    assert first.success and second.success
    np.testing.assert_array_equal(first.x, second.x)
    np.testing.assert_array_equal(first.u, second.u)
    assert [h.merit for h in first.history] == [h.merit for h in second.history]


@pytest.mark.slow  # the script on two guesses with two back-ends: 3 s
def test_the_example_script_runs_and_reports(capsys):
    # Two guesses each (a uniform draw and a walk): the study of 50 is the slow test above.
    assert random_guesses.main(["--nodes", "40", "--count", "2", "--required", "2"]) == 0
    out = capsys.readouterr().out
    assert "clarabel: 2 of 2 guesses reached the optimum" in out
    assert "osqp: 2 of 2 guesses reached the optimum" in out
    assert out.count("histogram:") == 2
    # Demanding more than can be reached is a failure.
    assert random_guesses.main(["--nodes", "40", "--count", "1", "--required", "2", "--solvers", "clarabel"]) == 1
