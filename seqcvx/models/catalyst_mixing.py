"""The catalyst mixing problem of COPS 3.0: the mix of two catalysts along a reactor that yields most product.

COPS 3.0 problem 14 (E. D. Dolan, J. J. Moré and T. S. Munson, *Benchmarking Optimization
Software with COPS 3.0*, Argonne National Laboratory, ANL/MCS-TM-273, 2004, §14): the reactions
A <-> B -> C along a tubular reactor of unit length (the "time"); the control
``u`` is the fraction of the catalyst that speeds up A <-> B (``1 - u`` speeds up B -> C).
Dimensionless.  States ``(x1, x2)``: the mole fractions of A and B:

    x1' = u (10 x2 - x1),   x2' = u (x1 - 10 x2) - (1 - u) x2,

``0 <= u <= 1``, ``x(0) = (1, 0)``, ``t_f = 1`` fixed; minimise ``-1 + x1(1) + x2(1)`` (minus the
product C made).  The optimal ``u`` is bang-singular-bang.

The formulation is COPS's AMPL model as transcribed in JuMP by MadNLP/COPSBenchmark.jl
(``ext/COPSBenchmarkJuMP/catmix.jl``, whose smoothing term has weight ``alpha = 0``).  Published
optimum (:data:`CATALYST_MIXING_VALUE`): ``-0.0480556`` by COPS's three-point collocation on 100
intervals.
"""

from __future__ import annotations

import numpy as np

from ..problem.problem import Problem

__all__ = ["CATALYST_MIXING_VALUE", "catalyst_mixing"]

#: COPS 3.0's published optimum of catalyst mixing (three-point collocation, nh = 100) [-].
CATALYST_MIXING_VALUE = -0.0480556


def _dynamics(x: np.ndarray, u: np.ndarray) -> np.ndarray:
    """COPS's reactor, vectorised: x of shape (K, 2), u of shape (K, 1), result (K, 2); complex-step safe."""
    a, b, mix = x[:, 0], x[:, 1], u[:, 0]
    exchange = mix * (10.0 * b - a)
    return np.stack([exchange, -exchange - (1.0 - mix) * b], axis=1)


def catalyst_mixing(N: int = 100) -> Problem:
    """COPS 3.0's catalyst mixing as a fixed-horizon :class:`~seqcvx.Problem`.

    Minimise ``-1 + x1(1) + x2(1)`` subject to ``x1' = u (10 x2 - x1)``,
    ``x2' = u (x1 - 10 x2) - (1 - u) x2``, ``0 <= u <= 1``, ``x(0) = (1, 0)``, horizon 1.
    Dimensionless.  No Jacobians (complex step).

    Default guess (seqcvx's): ``u = 1/2`` (the middle of its bounds) on every interval.

    Parameters
    ----------
    N : int
        Number of ZOH intervals (validated by :class:`~seqcvx.Problem`).

    Returns
    -------
    Problem
        States ``(x1, x2)``, control ``u``.  The optimum tends to about -0.04805568 as N grows;
        COPS publishes :data:`CATALYST_MIXING_VALUE` = -0.0480556.
    """
    return Problem(
        _dynamics, np.array([1.0, 0.0]), n_u=1, horizon=1.0, N=N,
        objective=lambda X, U: -1.0 + X[-1, 0] + X[-1, 1],
        u_bounds=([0.0], [1.0]),
        state_names=("x1", "x2"),
        control_names=("u",),
        state_units=("-", "-"),
        control_units=("-",),
        name="catalyst mixing",
    )
