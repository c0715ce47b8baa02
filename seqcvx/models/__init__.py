"""Ready-made problems: the electric car (the flagship), the Van der Pol oscillator, and two with known answers:
the minimum-energy double integrator and the brachistochrone (free final time)."""

from .brachistochrone import COST_SCALE, brachistochrone, brachistochrone_time, brachistochrone_trajectory
from .car import SEED_PANELS, CarParameters, electric_car, seed_pulse
from .double_integrator import double_integrator, double_integrator_control, double_integrator_energy
from .oscillator import van_der_pol

__all__ = [
    "SEED_PANELS", "CarParameters", "electric_car", "seed_pulse", "van_der_pol",
    "double_integrator", "double_integrator_energy", "double_integrator_control",
    "brachistochrone", "brachistochrone_time", "brachistochrone_trajectory", "COST_SCALE",
]
