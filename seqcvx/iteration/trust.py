"""The trust region of the iteration: its proximal weight and its hard radius, adapted from how well the model
predicted."""

from __future__ import annotations

import math

import numpy as np

__all__ = ["TrustWeight", "TrustRadius"]


class TrustWeight:
    """Adapts the proximal weight ``w`` from the ratio ρ of actual to predicted reduction.

    ρ < 0.01: reject, ``w × 2``; ρ < 0.1: accept, ``w × 2``; ρ < 0.4: accept, keep
    (unless the step left virtual control); otherwise accept, ``w × 0.5`` — but never
    below twice the last weight that produced a rejection (a floor that halves on every
    accepted step), so the weight does not fall straight back to a value that has just
    failed.  A step whose model was as good as exact (``|ρ - 1| <= 0.1``), unless the step before it
    was rejected, lowers the weight and that floor ten times instead, as Levenberg-Marquardt does when
    its model is right.

    Parameters
    ----------
    initial : float
        The first weight.
    bounds : (float, float)
        Limits of the weight.

    Attributes
    ----------
    value : float
        The current weight.
    """

    #: Below this ratio a step is rejected.
    REJECT = 0.01
    #: Below this ratio an accepted step still tightens the region.
    POOR = 0.1
    #: From this ratio on the region is loosened.
    GOOD = 0.4
    #: The factor that loosens it.
    LOOSEN = 0.5
    #: The floor (twice the last weight that produced a rejection) decays by this on every accepted step.
    FLOOR_DECAY = 0.5
    #: A step whose ρ is within this of 1 had a model as good as exact ...
    EXACT_BAND = 0.1
    #: ... and the weight and its floor fall by this factor instead (the electric vehicle had spent 20 iterations
    #: halving the weight from 1e3 to its lower bound while every step gained what its model said; with the terminal
    #: equalities in the Riccati recursion, 73 -> 55 iterations).
    EXACT_LOOSEN = 0.1

    def __init__(self, initial: float, bounds: tuple[float, float]) -> None:
        self.value = float(initial)
        self.low, self.high = bounds
        self._floor = self.low
        self._after_rejection = False  # whether the last step was rejected

    def update(self, rho: float, *, held_back: bool = False) -> bool:
        """Adapt the weight to ``rho``; return whether the step is accepted.

        Parameters
        ----------
        rho : float
            Ratio of actual to predicted merit reduction of the step.
        held_back : bool
            The step left virtual control: a trusted model (ρ >= 0.1) then enlarges the
            region as if ρ were >= 0.8.

        Returns
        -------
        bool
            Whether the step is accepted (ρ >= 0.01).
        """
        if rho < self.REJECT:
            self._floor = max(self._floor, 2.0 * self.value)
            self.value = min(2.0 * self.value, self.high)
            self._after_rejection = True
            return False
        exact = abs(rho - 1.0) <= self.EXACT_BAND and not self._after_rejection
        self._after_rejection = False
        self._floor = max((self.EXACT_LOOSEN if exact else self.FLOOR_DECAY) * self._floor, self.low)
        if rho < self.POOR:
            self.value = min(2.0 * self.value, self.high)
        elif rho >= self.GOOD or held_back:
            self.value = max((self.EXACT_LOOSEN if exact else self.LOOSEN) * self.value, self._floor, self.low)
        return True

    def tighten(self, factor: float) -> None:
        """Multiply the weight by ``factor`` within its bounds.

        Parameters
        ----------
        factor : float
            Greater than 1 tightens the region, less than 1 loosens it.
        """
        self.value = float(np.clip(factor * self.value, self.low, self.high))


class TrustRadius:
    """The hard trust region's radius Δ on the scaled step, which makes a rejected step's successor shorter.

    The proximal weight alone does not bound a step once the penalties' weights dwarf it (a step of 9.9 scaled
    units was rejected again and again at ``w = 1e6`` under weights of 1e7).  After a rejected step the
    doubled weight usually shortens the next one; a rejected step that it did not shorten (at least
    ``STALLED`` of the rejected step before it), and any rejected step once the box is in place, sets
    ``Δ = SHRINK × step`` (the step's largest scaled change): the next subproblem is boxed to
    ``|ẑ - z̄̂| <= Δ`` and its step is strictly shorter, so no step is rejected a third time at the same
    length.  Boxing after every rejection (``Δ = SHRINK × step`` or ``STALLED × step`` after the first)
    was measured to slow the pendulums' tails from 40 and 54 iterations to 51 and 63-64.  A step accepted
    with ρ >= ``TrustWeight.GOOD`` under the box sets ``Δ = EXPAND × step``: room for a far longer step, but
    not the unbounded one whose rejections the box ended (the electric vehicle's exact-dynamics steps of 1e3
    scaled units, rejected after every good step of 30 while the box was dropped on good steps: 55 iterations,
    26 with the box kept).  (Doubling Δ on such steps held the README's point mass to steps doubling from 3e-3
    for ten iterations, and it stopped 1e-4 short; a factor of 4 left the electric vehicle at MAX_ITERATIONS.)
    A rejected step more than ``GROWN`` times the last accepted one (the weight had fallen tenfold after an exact
    model and the next step grew 375-fold: particle steering's, rejected eight times while the doubled weight and
    the halved box brought it back) sets ``Δ = GROWN ×`` that accepted step: the step returns to the region where
    the model was last found good.  (Tuned / development / validation parts 328 / 669 / 248 -> 330 / 639 / 234
    iterations: particle steering 23 -> 16, the insurance model 51 -> 42, quadrotor_ocp 44 -> 32, the hang glider
    81 -> 67; but the 10 s pendulum 55 -> 64; with 8 instead of 4: 324 / 666 / 248; with 2: 350 / 657.)

    Attributes
    ----------
    value : float
        The radius in scaled units; ``inf`` for none.
    """

    #: A rejected step's successor is at most this fraction of it.
    SHRINK = 0.5
    #: A rejected step at least this fraction of the rejected step before it was not shortened by the weight.
    STALLED = 0.9
    #: A good step under the box leaves the next one this many times its length.
    EXPAND = 8.0
    #: A rejected step longer than this many times the last accepted one leaves the next one at most that long.
    GROWN = 4.0

    def __init__(self) -> None:
        self.value = math.inf
        self._rejected = math.nan  # the last step, if it was rejected
        self._accepted = math.inf  # the last accepted step

    def update(self, accepted: bool, rho: float, step: float) -> None:
        """Adapt the radius to a judged step.

        Parameters
        ----------
        accepted : bool
            Whether the step was accepted.
        rho : float
            Its ratio of actual to predicted merit reduction (NaN when none was predicted).
        step : float
            Its largest scaled change.
        """
        if not math.isfinite(step):
            return
        if not accepted:
            if math.isfinite(self.value) or step >= self.STALLED * self._rejected:
                self.value = self.SHRINK * min(step, self.value)
            if step > self.GROWN * self._accepted:
                self.value = min(self.value, self.GROWN * self._accepted)
            self._rejected = step
            return
        self._accepted = step
        self._rejected = math.nan
        if rho >= TrustWeight.GOOD:
            self.value = self.EXPAND * step if math.isfinite(self.value) else math.inf

    def shrink(self, step: float) -> None:
        """Box the next step to ``SHRINK`` times ``step`` (a step rejected outright: the functions were not finite
        at its end).

        Parameters
        ----------
        step : float
            The rejected step's largest scaled change.
        """
        if math.isfinite(step):
            self.value = self.SHRINK * min(step, self.value)
            self._rejected = step
