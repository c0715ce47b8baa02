"""Rao and Mease's hyper-sensitive problem on the horizon t_f = 50: a stiff boundary-layer problem.

A. V. Rao and K. D. Mease, "Eigenvector approximate dichotomic basis method for solving hyper-sensitive optimal
control problems", Optimal Control Applications and Methods 21 (2000): state ``x``, control ``u``,

    x' = -x³ + u,   x(0) = 1.5,   x(t_f) = 1,   minimise  J = ∫_0^{t_f} (x² + u²) / 2 dt.

The solution leaves x(0) in a boundary layer, stays near the equilibrium 0 and climbs to 1 in a final layer (the
layers are about one time unit thick, the linearisation about 0 having eigenvalues ±1).  GPOPS-II's example uses
t_f = 10000; this module uses t_f = 50, the horizon of PSOPT's ``examples/hypersensitive/hypersensitive.cxx``
(github.com/PSOPT/psopt), which bounds ``x`` and ``u`` in [-50, 50] (inactive, left out here) and reports
J = 1.330826 (``doc/SQP_ALL_EXAMPLES.csv``, IPOPT, Legendre pseudospectral, meshes of 25 and 50 nodes).

The ``x²/2`` part of the integrand is a cost state ``c' = x²/2`` (c(0) = 0), exact to the RK4 flow; the ``u²/2``
part is exact under the zero-order hold, ``Σ_k u_k² Δt / 2``; the objective is ``c(t_f) + Σ_k u_k² Δt / 2``.
N = 400 (Δt = 0.125, 2 RK4 substeps) so that the layers span several intervals: IPOPT's optimum of this
transcription is 1.40099, 1.34992, 1.33574 at N = 100, 200, 400 (second order, Richardson limit about 1.3310,
0.015 % from PSOPT's value).  Its re-simulation finds 2 substeps too coarse for the layers (1.2e-5 scaled at
the converged nodes): seqcvx raises them to 8 and the problem set compares it with IPOPT on that flow.
Guess: PSOPT's, ``u = 0`` and ``x = 1`` (here from the node after x0), the cost state its integral ``t / 2``.
"""

from __future__ import annotations

import numpy as np

import seqcvx
from published.common import Case, shooting_from

X0, XF = 1.5, 1.0
DURATION = 50.0


def dynamics(x: np.ndarray, u: np.ndarray) -> np.ndarray:
    """``(x, c)' = (-x³ + u, x²/2)``, vectorised: x of shape (K, 2), u of shape (K, 1), result (K, 2)."""
    return np.stack([-x[:, 0] ** 3 + u[:, 0], 0.5 * x[:, 0] ** 2], axis=1)


def guess(N: int) -> dict[str, np.ndarray]:
    """PSOPT's starting point ``x = 1``, ``u = 0``; the cost state ``t / 2`` along it."""
    t = np.linspace(0.0, DURATION, N + 1)
    x = np.stack([np.ones(N + 1), 0.5 * t], axis=1)
    x[0, 0] = X0
    return {"x": x, "u": np.zeros((N, 1))}


def problem(N: int = 400) -> seqcvx.Problem:
    """The hyper-sensitive problem (t_f = 50) on N intervals from PSOPT's guess."""
    import cvxpy as cp

    dt = DURATION / N
    return seqcvx.Problem(
        dynamics, np.array([X0, 0.0]), n_u=1, horizon=DURATION, N=N,
        objective=lambda X, U: X[-1, 1] + 0.5 * dt * cp.sum_squares(U),
        constraints=lambda X, U: [X[-1, 0] == XF],
        initial_guess=guess(N),
        state_names=("x", "cost"), control_names=("u",), name="hyper-sensitive",
    )


def reference(N: int = 400):
    """IPOPT's NLP on the same transcription."""
    import casadi as ca

    dt = DURATION / N
    return shooting_from(problem(N), lambda X, U, T, P: X[1, -1] + 0.5 * dt * ca.sumsqr(U), terminal={0: XF})


CASE = Case(
    "hypersensitive", problem, reference, 400,
    source="Rao & Mease, OCAM 21 (2000); PSOPT examples/hypersensitive (t_f = 50)",
    published=1.330826,
    published_note="PSOPT, t_f = 50: IPOPT on Legendre pseudospectral meshes of 25 and 50 nodes "
                   "(doc/SQP_ALL_EXAMPLES.csv)",
)
