"""What the iteration spends: no subproblem solved twice for nothing, no curvature at a converged reference."""

import numpy as np
import pytest

import seqcvx
import seqcvx.iteration.solve as scvx
from seqcvx.iteration.subproblem import Subproblem
from seqcvx.models import brachistochrone, unicycle_keep_out


@pytest.mark.parametrize("kind", ["car", "keep_out"])
def test_no_subproblem_is_solved_twice_in_a_row(monkeypatch: pytest.MonkeyPatch, kind: str) -> None:
    """A penalty change the program cannot see must not cost a second, identical solve."""
    programs: list[tuple] = []
    original = Subproblem.program

    def recording(self, *args, **kwargs):
        program = original(self, *args, **kwargs)
        programs.append((program.P.data.copy(), program.q.copy(), program.A.data.copy(), program.b.copy()))
        return program

    monkeypatch.setattr(Subproblem, "program", recording)
    if kind == "car":
        problem = seqcvx.electric_car(N=40)
    else:
        problem = unicycle_keep_out(N=30)
    result = seqcvx.solve(problem)
    assert result.success
    repeats = [k for k in range(1, len(programs)) if all(
        a.shape == b.shape and np.array_equal(a, b) for a, b in zip(programs[k - 1], programs[k], strict=True))]
    assert repeats == []
    assert len(programs) >= result.iterations


@pytest.mark.parametrize("kind", ["brachistochrone", "keep_out"])
def test_curvature_is_computed_where_it_is_used(monkeypatch: pytest.MonkeyPatch, kind: str) -> None:
    """After every accepted step but the converged one (and a multiplier jump's); the answer is IPOPT's (README's
    test-set table)."""
    computed: list[int] = []
    original = scvx._Solve.curvature

    def recording(self, reference, candidate):
        computed.append(len(self.history))
        return original(self, reference, candidate)

    monkeypatch.setattr(scvx._Solve, "curvature", recording)
    problem, ipopt = (brachistochrone(N=40), 0.8056284006) if kind == "brachistochrone" else \
        (unicycle_keep_out(N=50), 2.204435673)
    result = seqcvx.solve(problem)
    assert result.success
    assert result.cost == pytest.approx(ipopt, rel=1e-8)
    expected, last = [], None
    for h in (h for h in result.history if h.accepted):
        # (multipliers an order of magnitude above the last accepted step's give a first-order step instead)
        jump = last is not None and h.multiplier > scvx.MULTIPLIER_JUMP * last
        last = h.multiplier if np.isfinite(h.multiplier) else last
        if h.iteration < result.iterations and not jump:
            expected.append(h.iteration)
    assert computed == expected
