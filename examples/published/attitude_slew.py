"""A rest-to-rest slew of a rigid body on the least torque effort, the final attitude reached up to the sign of
its quaternion: a nonlinear boundary condition (issue 20).

A rigid body with principal inertias ``J = diag(1, 2, 3)`` kg m² (an asymmetric body, after the reorientation
problems of K. D. Bilimoria and B. Wie, *Time-optimal three-axis reorientation of a rigid spacecraft*, J.
Guidance 16(3), 1993), attitude quaternion ``q = (q0, q1, q2, q3)`` (scalar first), body rates ``ω``, torques ``τ``,
``|τ_i| <= 1`` N m:

    q' = ½ q ⊗ (0, ω),   ω' = J⁻¹ (τ - ω × J ω),

from rest at ``q = (1, 0, 0, 0)`` to rest at the attitude of a rotation by 270° about ``(1, 1, 1) / √3``, in 4 s,
minimising ``∫ |τ|² dt``.  The quaternions ``q_f`` and ``-q_f`` are the same attitude; a linear condition ``q(t_f)
= q_f`` would force the long way round (270°), while ``1 - (q(t_f) · q_f)² = 0`` (``boundary_constraints``) lets
the body turn the short way (90° the other way).  N = 60, seqcvx's default guess (no torque, the body at rest).

No published value: IPOPT on the same transcription (the same condition on the last node) is the reference.
Added with issue 20, after the validation third was drawn: development.
"""

from __future__ import annotations

import numpy as np

import seqcvx
from published.common import Case, shooting_from

INERTIA = np.array([1.0, 2.0, 3.0])
TORQUE_MAX = 1.0
DURATION = 4.0
ANGLE = np.deg2rad(270.0)
AXIS = np.ones(3) / np.sqrt(3.0)
FINAL = np.concatenate([[np.cos(ANGLE / 2.0)], np.sin(ANGLE / 2.0) * AXIS])


def dynamics(x: np.ndarray, u: np.ndarray) -> np.ndarray:
    """``(q, ω)'``, vectorised: x of shape (K, 7), u of shape (K, 3)."""
    q0, q1, q2, q3 = x[:, 0], x[:, 1], x[:, 2], x[:, 3]
    wx, wy, wz = x[:, 4], x[:, 5], x[:, 6]
    Jx, Jy, Jz = INERTIA
    return np.stack([0.5 * (-q1 * wx - q2 * wy - q3 * wz),
                     0.5 * (q0 * wx + q2 * wz - q3 * wy),
                     0.5 * (q0 * wy - q1 * wz + q3 * wx),
                     0.5 * (q0 * wz + q1 * wy - q2 * wx),
                     (u[:, 0] - (Jz - Jy) * wy * wz) / Jx,
                     (u[:, 1] - (Jx - Jz) * wz * wx) / Jy,
                     (u[:, 2] - (Jy - Jx) * wx * wy) / Jz], axis=1)


def up_to_sign(x0: np.ndarray, xN: np.ndarray) -> np.ndarray:
    """The final attitude, either sign of its quaternion: ``1 - (q(t_f) · q_f)² = 0``."""
    return np.array([1.0 - (xN[:4] @ FINAL) ** 2])


def problem(N: int = 60) -> seqcvx.Problem:
    """The slew on N intervals, rest to rest, the default guess."""
    import cvxpy as cp

    return seqcvx.Problem(
        dynamics, np.array([1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]), n_u=3, horizon=DURATION, N=N,
        objective=lambda X, U: cp.sum_squares(U) * (DURATION / N),
        constraints=lambda X, U: [X[-1, 4:] == 0.0],
        u_bounds=([-TORQUE_MAX] * 3, [TORQUE_MAX] * 3),
        boundary_constraints=up_to_sign, boundary_names=("final attitude up to sign",),
        state_names=("q0", "q1", "q2", "q3", "wx", "wy", "wz"), control_names=("tx", "ty", "tz"),
        state_units=("", "", "", "", "rad/s", "rad/s", "rad/s"), control_units=("N m", "N m", "N m"),
        name="attitude slew",
    )


def reference(N: int = 60):
    """IPOPT's NLP on the same transcription, the attitude condition an equality on the last node."""
    import casadi as ca

    def objective(X, U, T, P):
        return ca.sumsqr(U) * (DURATION / N)

    def attitude(X, U, T, P):
        return [1.0 - ca.dot(X[:4, -1], ca.DM(FINAL)) ** 2]

    return shooting_from(problem(N), objective, terminal={4: 0.0, 5: 0.0, 6: 0.0}, equalities=attitude)


CASE = Case("attitude_slew", problem, reference, 60,
            source="rigid-body rest-to-rest slew, inertias of an asymmetric body (after Bilimoria & Wie, "
                   "J. Guidance 16(3) 1993); the quaternion's double cover as a nonlinear boundary condition")
