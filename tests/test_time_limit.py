"""``time_limit`` covers the whole solve, the final re-simulation included (issue 17, section 4).

The solve's clock is faked (``seqcvx.iteration.time_budget.time``), and each kind of work advances it
by a set amount, so the tests check the bookkeeping exactly and do not depend on the machine's speed.
"""

from __future__ import annotations

import dataclasses
import math

import pytest

import seqcvx
from seqcvx.iteration import solve as solve_module
from seqcvx.iteration import time_budget
from seqcvx.iteration.subproblem import Subproblem

#: Fake seconds each kind of work takes.
SIMULATION, LINEARISATION, SUBPROBLEM = 0.2, 0.05, 0.3


class _Clock:
    """A ``time`` module whose ``perf_counter`` only moves when the work below moves it."""

    def __init__(self) -> None:
        self.now = 0.0

    def perf_counter(self) -> float:
        return self.now


@pytest.fixture
def clock(monkeypatch):
    """The fake clock, with the re-simulation, the linearisations and the subproblems costing fake seconds
    (a subproblem given less time than it needs stops at its limit, as the back-ends do)."""
    clock = _Clock()
    monkeypatch.setattr(time_budget, "time", clock)
    clock.simulations = 0
    clock.limits = []

    def simulate(*args, **kwargs):
        clock.now += SIMULATION
        clock.simulations += 1
        return seqcvx.simulate(*args, **kwargs)

    def costing(function, seconds):
        def timed(model, x, *args, **kwargs):
            clock.now += seconds * (x.shape[0] if x.ndim == 3 else 1)  # discretize_many: one per trajectory
            return function(model, x, *args, **kwargs)
        return timed

    real_solve = Subproblem.solve

    def solve(self, *args, time_limit, **kwargs):
        clock.limits.append((clock.now, time_limit))
        solution = real_solve(self, *args, time_limit=math.inf, **kwargs)
        clock.now += min(SUBPROBLEM, time_limit)
        if time_limit < SUBPROBLEM:
            return dataclasses.replace(solution, status="time_limit")
        return solution

    monkeypatch.setattr(solve_module, "simulate", simulate)
    monkeypatch.setattr(solve_module, "discretize", costing(solve_module.discretize, LINEARISATION))
    monkeypatch.setattr(solve_module, "discretize_many", costing(solve_module.discretize_many, LINEARISATION))
    monkeypatch.setattr(Subproblem, "solve", solve)
    return clock


def test_the_limit_holds_with_the_final_re_simulation(clock):
    # Unlimited, the car takes 7 iterations, over 6 fake seconds of subproblems and curvatures alone.
    result = seqcvx.solve(seqcvx.electric_car(40), time_limit=2.5)
    assert result.status is seqcvx.Status.TIME_LIMIT
    assert 1 <= result.iterations < 7
    assert result.solve_time <= 2.5  # the end's re-simulation (0.2 fake s) included
    assert clock.simulations == 2  # the guess's, which measured the end, and the end's own
    reserve = time_budget.RESERVE_FACTOR * SIMULATION
    for now, limit in clock.limits:  # no solver was given time the end needs
        assert now + limit <= 2.5 - reserve - LINEARISATION + 1e-12


def test_a_limit_the_end_already_needs_takes_no_step_and_re_simulates_once(clock):
    # The set-up (one linearisation, the guess's re-simulation) leaves less than the reserve of 4 x 0.2 s.
    result = seqcvx.solve(seqcvx.electric_car(40), time_limit=1.0)
    assert result.status is seqcvx.Status.TIME_LIMIT and result.iterations == 0
    assert clock.simulations == 1 and not clock.limits  # the guess's re-simulation is the end's
    assert result.solve_time == pytest.approx(LINEARISATION + SIMULATION)
    assert result.simulation.node_error.shape == result.x.shape


def test_without_a_limit_the_guess_is_not_re_simulated(clock):
    result = seqcvx.solve(seqcvx.electric_car(40))
    assert result.success
    assert clock.simulations == 1
    assert all(limit == math.inf for _, limit in clock.limits)
