"""Ready-made problems."""

from .electric_car import CarParameters, electric_car, seed_pulse

__all__ = ["CarParameters", "electric_car", "seed_pulse"]
