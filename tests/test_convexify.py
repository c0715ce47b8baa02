"""The Riccati convexification (``seqcvx.iteration.convexify``): an equal convex form of a stage-wise quadratic on the
linearised dynamics from the fixed initial state (δx_0 = 0: the cost-to-go taken out of block 0 is P_0's), its
linear terms for constant terms d, and the lift of a stage with negative curvature."""

from __future__ import annotations

import numpy as np
import pytest

from seqcvx.iteration.convexify import riccati_convexify

N, n, n_u = 6, 3, 2


def _random_problem(rng: np.random.Generator, convex: bool = True):
    A = np.eye(n) + 0.3 * rng.standard_normal((N, n, n))
    B = rng.standard_normal((N, n, n_u))
    G = np.empty((N + 1, n + n_u, n + n_u))
    for b in range(N + 1):
        M = rng.standard_normal((n + n_u, n + n_u))
        G[b] = M @ M.T + 0.1 * np.eye(n + n_u) if convex else M + M.T
    return A, B, G


def _rollout(A, B, x0, u, d):
    x = [x0]
    for k in range(N):
        x.append(A[k] @ x[-1] + B[k] @ u[k] + d[k])
    return np.array(x)


def _original(G, x, u):
    blocks = [np.r_[x[k], u[k]] for k in range(N)] + [np.r_[x[N], u[N - 1]]]
    return sum(0.5 * z @ G[b] @ z for b, z in enumerate(blocks))


def _convex(form, linear, x, u):
    return sum(0.5 * np.r_[x[k], u[k]] @ form.blocks[k] @ np.r_[x[k], u[k]] + linear[k] @ np.r_[x[k], u[k]]
               for k in range(N))


def test_the_convex_form_equals_the_quadratic_on_the_dynamics():
    rng = np.random.default_rng(1)
    A, B, G = _random_problem(rng)
    form = riccati_convexify(G, A, B, n_u, 1e-9)
    assert not np.any(form.regularisation)
    assert np.all(np.linalg.eigvalsh(form.blocks[:N]) >= -1e-9)  # every block convex
    np.testing.assert_array_equal(form.blocks[N], 0.0)
    zero = np.zeros((N, n))
    for _ in range(3):
        x0, u = np.zeros(n), rng.standard_normal((N, n_u))
        x = _rollout(A, B, x0, u, zero)
        assert _convex(form, form.linear(zero), x, u) == pytest.approx(_original(G, x, u), rel=1e-10)


def test_with_constant_terms_the_forms_differ_by_a_constant_only():
    rng = np.random.default_rng(2)
    A, B, G = _random_problem(rng)
    form = riccati_convexify(G, A, B, n_u, 1e-9)
    d = rng.standard_normal((N, n))
    linear = form.linear(d)
    gaps = []
    for _ in range(3):
        x0, u = np.zeros(n), rng.standard_normal((N, n_u))
        x = _rollout(A, B, x0, u, d)
        gaps.append(_convex(form, linear, x, u) - _original(G, x, u))
    assert np.ptp(gaps) <= 1e-9 * max(1.0, abs(gaps[0]))


def test_an_indefinite_quadratic_is_made_convex_and_only_where_it_had_to_be():
    rng = np.random.default_rng(3)
    A, B, G = _random_problem(rng, convex=False)
    form = riccati_convexify(G, A, B, n_u, 1e-9)
    assert np.any(form.regularisation)
    assert np.all(np.linalg.eigvalsh(form.blocks[:N]) >= -1e-8 * np.abs(form.blocks).max())
    # On the dynamics the convex form is the input plus what was added, nothing else.
    lifted = G + form.regularisation
    zero = np.zeros((N, n))
    x0, u = np.zeros(n), rng.standard_normal((N, n_u))
    x = _rollout(A, B, x0, u, zero)
    assert _convex(form, form.linear(zero), x, u) == pytest.approx(_original(lifted, x, u), rel=1e-9)


@pytest.mark.parametrize(("mirror", "added"), [(1.0, 4.0), (0.5, 3.0), (0.0, 2.0)])
def test_negative_curvature_is_mirrored_by_the_given_fraction(mirror, added):
    # One interval, x' = x + u: the reduced Hessian in u of 0.5 (-3 u^2) + 0.5 (x + u)^2 at x = 0 is -2.
    A, B = np.ones((1, 1, 1)), np.ones((1, 1, 1))
    G = np.zeros((2, 2, 2))
    G[0] = [[0.0, 0.0], [0.0, -3.0]]
    G[1] = [[1.0, 0.0], [0.0, 0.0]]
    form = riccati_convexify(G, A, B, 1, 1e-12, mirror)
    # Raised from -2 to max(floor, 2 mirror): 2 (1 + mirror) added, up to the relative floor 1e-6 * 3.
    assert form.regularisation[0, 1, 1] == pytest.approx(added, abs=1e-5)
    assert np.count_nonzero(form.regularisation) == 1


def test_the_users_quadratic_is_placed_in_the_first_block_holding_both_columns():
    """layout.user_blocks: (block, row in block, column in block, value) per entry, or None for a coupling."""
    import scipy.sparse as sp

    from seqcvx.iteration.layout import user_blocks

    # Three blocks over (x_k, u_k, q): x at columns 0..2, u at 3..4 (block 2 holds u_1 again), q at column 5.
    block_cols = np.array([[0, 3, 5], [1, 4, 5], [2, 4, 5]])
    P = sp.coo_array(([2.0, 3.0, 5.0, 7.0, 11.0], ([0, 1, 4, 5, 2], [3, 1, 4, 5, 5])), shape=(6, 6))
    b, i, j, v = user_blocks(P, block_cols)
    # (x_0, u_0) -> block 0; (x_1, x_1) -> block 1; (u_1, u_1) -> block 1, its first; (q, q) -> block 0;
    # (x_2, q) -> block 2.
    np.testing.assert_array_equal(b, [0, 1, 1, 0, 2])
    np.testing.assert_array_equal(i, [0, 0, 1, 2, 0])
    np.testing.assert_array_equal(j, [1, 0, 1, 2, 2])
    np.testing.assert_array_equal(v, [2.0, 3.0, 5.0, 7.0, 11.0])
    coupling = sp.coo_array(([1.0], ([0], [1])), shape=(6, 6))  # x_0 with x_1: in no block together
    assert user_blocks(coupling, block_cols) is None
    empty = user_blocks(sp.coo_array((6, 6)), block_cols)
    assert all(part.size == 0 for part in empty)


@pytest.mark.parametrize("n_u", [1, 2, 3, 4, 6])
def test_the_generated_recursion_is_the_numpy_loops_to_rounding(n_u):
    """The recursion by CasADi (riccati_kernel: the smallest eigenvalue of M_uu and its inverse in closed form up to
    three controls, by Jacobi sweeps and a Cholesky factor from four on) against the same recursion written with
    numpy (LAPACK's eigenvalues and solves), on indefinite blocks where stages are lifted (mirrored) and others
    not."""
    from seqcvx.iteration.convexify import RELATIVE_FLOOR
    from seqcvx.iteration.riccati_kernel import riccati_kernel

    rng = np.random.default_rng(7 + n_u)
    N, n_xi = 40, 3
    n_b = n_xi + n_u
    G = rng.standard_normal((N, n_b, n_b))
    G = G + G.transpose(0, 2, 1)
    G[:, n_xi:, n_xi:] += 0.8 * (n_u - 1) * np.eye(n_u)  # (more controls: more stages indefinite; some kept not)
    G[-1, n_xi:, n_xi:] = 2.0 * np.eye(n_u)  # the last stage's M_uu (P is zero there) a multiple of the identity
    E = 0.4 * rng.standard_normal((N, n_xi, n_b))
    floor, mirror = 1e-3, 0.5
    P = np.zeros((n_xi, n_xi))
    lifted, costs, lifts = np.empty_like(G), np.empty((N, n_xi, n_xi)), np.zeros(N)
    for k in range(N - 1, -1, -1):
        M = G[k] + E[k].T @ P @ E[k]
        lowest, least = np.linalg.eigvalsh(M[n_xi:, n_xi:])[0], max(floor, RELATIVE_FLOOR * np.abs(M).max())
        if lowest < least:
            lifts[k] = max(least, -mirror * lowest) - lowest
            M[n_xi:, n_xi:] += lifts[k] * np.eye(n_u)
        P = M[:n_xi, :n_xi] - M[:n_xi, n_xi:] @ np.linalg.solve(M[n_xi:, n_xi:], M[n_xi:, :n_xi])
        lifted[k], costs[k] = M, P
    ours = riccati_kernel(n_xi, RELATIVE_FLOOR, n_u).recursion(G, E, floor, mirror)
    assert 5 < np.count_nonzero(lifts) < N  # both branches taken
    for theirs, mine in zip((lifted, costs, lifts), ours, strict=True):
        assert np.max(np.abs(theirs - mine)) <= 1e-10 * (1.0 + np.max(np.abs(theirs)))


def test_the_generated_recursion_takes_one_to_six_controls():
    from seqcvx.iteration.riccati_kernel import RiccatiKernel

    with pytest.raises(ValueError, match="'n_u' must be 1 to 6, got 7"):
        RiccatiKernel(3, 1e-6, 7)


@pytest.mark.parametrize("n", [4, 5, 6])
def test_the_jacobi_sweeps_find_the_smallest_eigenvalue(n):
    """The smallest eigenvalue the generated stage takes for four to six controls, against LAPACK's: random
    symmetric matrices, badly scaled ones (entries from 1e-3 to 1e4) and nearly diagonal ones (off-diagonal 1e-9, where
    a rotation must not divide by it), and a multiple of the identity (nothing to rotate)."""
    import casadi

    from seqcvx.iteration.riccati_kernel import _smallest_eigenvalue

    A = casadi.SX.sym("A", n, n)
    smallest = casadi.Function("smallest", [A], [_smallest_eigenvalue(casadi, A)])
    rng = np.random.default_rng(n)
    matrices = [2.5 * np.eye(n)]
    for _ in range(30):
        X = rng.standard_normal((n, n))
        matrices += [X + X.T, 1e-3 * X @ X.T + np.diag(rng.uniform(0.0, 1e4, n)),
                     np.diag(rng.standard_normal(n)) + 1e-9 * (X + X.T)]
    for M in matrices:
        values = np.linalg.eigvalsh(M)
        assert abs(float(smallest(M)) - values[0]) <= 1e-14 * np.max(np.abs(values))
