"""The proximal trust region of the iteration: its weight, adapted from how well the model predicted."""

from __future__ import annotations

import numpy as np

__all__ = ["TrustWeight"]


class TrustWeight:
    """Adapts the proximal weight ``w`` from the ratio ρ of actual to predicted reduction.

    ρ < 0.01: reject, ``w × 2``; ρ < 0.1: accept, ``w × 2``; ρ < 0.8: accept, keep
    (unless the step left virtual control); otherwise accept, ``w × 0.5`` — but never
    below twice the last weight that produced a rejection (a floor that halves on every
    accepted step), so the weight does not fall straight back to a value that has just
    failed.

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

    def __init__(self, initial: float, bounds: tuple[float, float]) -> None:
        self.value = float(initial)
        self.low, self.high = bounds
        self._floor = self.low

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
            return False
        self._floor = max(self.FLOOR_DECAY * self._floor, self.low)
        if rho < self.POOR:
            self.value = min(2.0 * self.value, self.high)
        elif rho >= self.GOOD or held_back:
            self.value = max(self.LOOSEN * self.value, self._floor, self.low)
        return True

    def tighten(self, factor: float) -> None:
        """Multiply the weight by ``factor`` within its bounds.

        Parameters
        ----------
        factor : float
            Greater than 1 tightens the region, less than 1 loosens it.
        """
        self.value = float(np.clip(factor * self.value, self.low, self.high))
