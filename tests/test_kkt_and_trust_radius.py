"""Issue 18, items 2 and 3: the KKT residual that CONVERGED needs, and a trust region that binds.

The KKT residual (``Iterate.kkt``, ``Result.kkt_residual``) is the transcribed problem's Lagrangian gradient at the
candidate with the subproblem's multipliers, its complementarity and its infeasibility
(:meth:`seqcvx.iteration.subproblem.Subproblem.kkt_residual`).  The radius
(:class:`~seqcvx.iteration.trust.TrustRadius`) boxes the step after a rejected step the proximal weight did not shorten.
"""

from __future__ import annotations

import math
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

import seqcvx
import seqcvx.models
from seqcvx.iteration import solve as solve_module
from seqcvx.iteration.trust import TrustRadius

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "examples"))
from published import planar_quadrotor, zermelo  # noqa: E402


@pytest.fixture(scope="module")
def car():
    return seqcvx.solve(seqcvx.electric_car(50))


def test_the_car_converges_at_a_kkt_point_in_six_iterations(car):
    assert car.success and car.iterations == 6  # (seven before the weight fell faster under exact models)
    assert car.kkt_residual <= 1e-6
    assert car.kkt_residual == car.history[-1].kkt
    # Far from the optimum the residual is large and it falls as the iteration converges.
    kkt = [h.kkt for h in car.history]
    assert kkt[0] > 1e-2 and kkt[-1] < 1e-3 * kkt[0]


@pytest.mark.parametrize("N", [100, 1000])
def test_a_step_accepted_at_a_solved_kkt_point_ends_the_iteration_whatever_its_length(monkeypatch, N):
    # After the Newton step's exact multipliers the car's residual is 7e-13; the next programs' steps gain nothing
    # but rounding and were rejected (or taken) once more before the small-step guard stopped the iteration.
    solved = seqcvx.solve(seqcvx.electric_car(N))
    assert solved.success and solved.iterations == 6
    assert solved.kkt_residual <= solve_module.KKT_SOLVED
    monkeypatch.setattr(solve_module, "KKT_SOLVED", 0.0)
    guarded = seqcvx.solve(seqcvx.electric_car(N))
    assert guarded.success and guarded.iterations == 7
    assert solved.cost == pytest.approx(guarded.cost, rel=1e-10)


def test_converged_needs_the_kkt_residual_below_its_tolerance(car):
    strict = seqcvx.solve(seqcvx.electric_car(50), kkt_tol=1e-15, max_iterations=10)
    # The car's residual bottoms out at 2e-14 (a Newton step's multipliers; the convex solver's near 1e-8): never
    # below 1e-15.
    assert not strict.success
    assert strict.status is seqcvx.Status.MAX_ITERATIONS
    assert min(h.kkt for h in strict.history) > 1e-15


@pytest.mark.parametrize("second_order", [True, False])
def test_the_residual_vanishes_at_the_optimum_with_and_without_the_riccati_form(second_order):
    # Van der Pol's subproblem with curvature is solved in the Riccati form, whose objective sits on the node
    # columns: its multipliers must still give a vanishing residual (they gave 8e-2 with the user's own form).
    result = seqcvx.solve(seqcvx.van_der_pol(100), second_order=second_order)
    assert result.success
    assert result.kkt_residual <= 1e-6


def test_kkt_tol_is_validated():
    with pytest.raises(seqcvx.ProblemDefinitionError, match="'kkt_tol' must be a finite positive number"):
        seqcvx.solve(seqcvx.electric_car(10), kkt_tol=0.0)


def test_the_radius_shrinks_a_step_the_weight_did_not():
    radius = TrustRadius()
    radius.update(False, -1.0, 2.0)  # a first rejection: the doubled weight may shorten the next step
    assert radius.value == math.inf
    radius.update(False, -1.0, 1.5)  # it did (by 25 %)
    assert radius.value == math.inf
    radius.update(False, -1.0, 1.45)  # it did not: boxed to half of it
    assert radius.value == pytest.approx(0.725)
    radius.update(False, -1.0, 0.725)  # boxed: halved on every rejection
    assert radius.value == pytest.approx(0.3625)
    radius.update(True, 0.2, 0.3)  # a poor accepted step keeps the box ...
    assert radius.value == pytest.approx(0.3625)
    radius.update(True, 0.9, 0.3)  # ... a good one leaves room for a step eight times as long
    assert radius.value == pytest.approx(2.4)
    radius.update(True, 0.9, 2.0)
    assert radius.value == pytest.approx(16.0)
    unboxed = TrustRadius()
    unboxed.update(True, 0.9, 5.0)  # without a box a good step sets none
    assert unboxed.value == math.inf


def test_an_infeasible_crossing_is_diagnosed_with_no_step_rejected_a_third_time():
    # Zermelo's crossing takes 5.46; within T <= 4 it cannot be made.  Before the radius, seqcvx ran to
    # MAX_ITERATIONS (100 and 300) with the weight at 1e6 and the same 9.9-unit step rejected again and again.
    result = seqcvx.solve(zermelo.problem(50, latest=4.0))
    assert result.status is seqcvx.Status.INFEASIBLE
    assert result.iterations <= 40
    history = result.history
    for first, second, third in zip(history, history[1:], history[2:], strict=False):
        if not first.accepted and not second.accepted:
            assert third.step < second.step or third.step < first.step


def test_the_feasible_crossing_converges_at_a_kkt_point():
    result = seqcvx.solve(zermelo.problem(50))
    assert result.success
    assert result.kkt_residual <= 1e-6
    assert np.all(np.abs(result.x[-1]) <= 1e-8)


#: IPOPT on the planar quadrotor's transcription from the default guess (examples/published/planar_quadrotor.py).
QUADROTOR_IPOPT = 203.40752158262663


def _below_the_disc(N: int) -> tuple[np.ndarray, np.ndarray]:
    s = np.linspace(0.0, 1.0, N + 1)
    x = np.zeros((N + 1, 6))
    x[:, 0], x[:, 1] = 8.0 * s, -2.0 * np.sin(np.pi * s)  # under the disc of radius 1.2 about (4, -0.3)
    x[1:-1, 3], x[1:-1, 4] = 2.0, -0.5 * np.pi * np.cos(np.pi * s[1:-1])
    return x, np.full((N, 2), 9.81 / 2)


@pytest.mark.slow  # 9 iterations and IPOPT's 12: 3 s
def test_the_quadrotor_from_a_guess_below_the_disc_converges_where_ipopt_does_from_it():
    """Issue 18, item 3: from below the disc it stopped CONVERGED at 203.410374 (1.4e-5 high) before the KKT test.
    IPOPT from this same guess stops at 203.408195; seqcvx reached IPOPT's 203.407522 of the default guess with its
    lifted Riccati form, and with the terminal equalities in the recursion (an exact model) it takes IPOPT's way."""
    import shooting_nlp

    N = 50
    x, u = _below_the_disc(N)
    spec = replace(planar_quadrotor.reference(N), x_guess=x, u_guess=u)
    ipopt = shooting_nlp.solve_shooting(spec)
    assert ipopt.success
    result = seqcvx.solve(planar_quadrotor.problem(N), initial_guess=(x, u))
    assert result.success, result.message
    assert result.cost <= ipopt.cost * (1.0 + 1e-8)  # IPOPT's local optimum from this guess, or lower
    assert result.cost >= QUADROTOR_IPOPT * (1.0 - 1e-8)  # not below the default guess's
    assert np.min(result.x[:, 1]) < -1.4  # it passed below the disc


@pytest.mark.slow  # Goddard's rocket twice: 10 s
def test_steps_that_beat_their_model_at_the_weights_floor_are_lengthened(monkeypatch):
    """Goddard's singular tail: at the trust weight's floor ρ stays at 1.0-1.7 step after step; lengthening such
    steps (x2, x4, x8 while the merit falls and the convex constraints hold) reaches the same optimum sooner.  (Without
    the Newton steps on the active set, which end that tail sooner still: tests/test_active_set_newton.py.)"""
    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "examples"))
    import references

    monkeypatch.setattr(seqcvx.iteration.solve._Solve, "newton", lambda self, reference, candidate, best: best)
    lengthened = seqcvx.solve(references.make_problem("goddard_rocket", 100))
    monkeypatch.setattr(seqcvx.iteration.solve, "EXTRAPOLATE", ())
    plain = seqcvx.solve(references.make_problem("goddard_rocket", 100))
    assert lengthened.success and plain.success
    assert lengthened.cost == pytest.approx(plain.cost, rel=1e-6)
    assert lengthened.iterations <= plain.iterations - 5


def test_no_second_order_correction_where_the_linear_models_missed_by_far_more_than_the_step(monkeypatch):
    """The robot arm's trial flows at its longest horizon miss their linear models by 1e23: a second-order
    correction of that is no program a convex solver can solve (PIQP spent its 250 iterations on each, Clarabel
    called them infeasible).  They are not tried; the iterates are the same as when they were tried and failed."""
    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "examples"))
    import references

    from seqcvx.iteration import subproblem as subproblem_module

    corrections = []
    plain = subproblem_module.Subproblem.solve

    def recorded(self, *args, **kwargs):
        solution = plain(self, *args, **kwargs)
        if kwargs.get("correction") is not None:
            corrections.append((float(np.max(np.abs(kwargs["correction"][0]))), solution.solved))
        return solution

    monkeypatch.setattr(subproblem_module.Subproblem, "solve", recorded)
    guarded = seqcvx.solve(references.make_problem("robot_arm", 100))
    tried = list(corrections)
    corrections.clear()
    monkeypatch.setattr(seqcvx.iteration.solve, "CORRECTION_LIMIT", math.inf)
    unguarded = seqcvx.solve(references.make_problem("robot_arm", 100))
    assert guarded.success and unguarded.success
    assert guarded.iterations == unguarded.iterations and guarded.cost == unguarded.cost
    assert all(missed < 1e3 for missed, _ in tried)
    far = [solved for missed, solved in corrections if missed > 1e3]
    assert len(far) >= 3 and not any(far)  # the ones left out were never solved


def test_a_rejected_step_grown_far_beyond_the_last_accepted_one_is_boxed_near_it():
    radius = TrustRadius()
    radius.update(True, 0.98, 0.01)  # a good step of 0.01 ...
    radius.update(False, -1.0, 0.03)  # ... a rejected one of three times that: the doubled weight shortens the next
    assert radius.value == math.inf
    radius.update(False, -300.0, 1.8)  # one 180 times as long: boxed to GROWN times the good step
    assert radius.value == pytest.approx(TrustRadius.GROWN * 0.01)
    radius.update(True, 0.9, 0.04)  # a good step under the box: EXPAND times it
    assert radius.value == pytest.approx(TrustRadius.EXPAND * 0.04)


def test_particle_steering_comes_back_to_its_models_reach_at_once(monkeypatch):
    """After an exact model the weight falls tenfold and the next step grows 375-fold; boxed to four times the
    last good step it is accepted at once instead of after eight rejections (COPS's 0.554577).  (16 iterations
    against 23 before a correction that left the step rejected was corrected once more; 16 against 18 since.)"""
    boxed = seqcvx.solve(seqcvx.models.particle_steering(100))
    monkeypatch.setattr(TrustRadius, "GROWN", math.inf)
    unboxed = seqcvx.solve(seqcvx.models.particle_steering(100))
    assert boxed.success and unboxed.success
    assert boxed.cost == pytest.approx(0.5545770239, rel=1e-8) and unboxed.cost == pytest.approx(boxed.cost, rel=1e-9)
    assert boxed.iterations <= unboxed.iterations - 2  # 16 against 18
