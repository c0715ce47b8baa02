"""Ready-made problems: the electric car (the flagship) and the Van der Pol oscillator."""

from .car import SEED_PANELS, CarParameters, electric_car, seed_pulse
from .oscillator import van_der_pol

__all__ = ["SEED_PANELS", "CarParameters", "electric_car", "seed_pulse", "van_der_pol"]
