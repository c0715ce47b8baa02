"""Ready-made problems: the electric car (the flagship), the Van der Pol oscillator, two with known answers (the
minimum-energy double integrator and the brachistochrone), and the public test set of issue 10: four problems of
COPS 3.0 (robot arm, particle steering, Goddard rocket, catalyst mixing), the pendulum swing-up, the unicycle
without obstacles and a feasibility-only double integrator.

:mod:`seqcvx.models.catalogue` lists the problem builders, for ``seqcvx list`` and ``seqcvx solve NAME``.  The
names below are imported from their modules on first use (PEP 562), so that the catalogue and the command line's
start do not load cvxpy.
"""

from __future__ import annotations

import importlib
import sys
import types
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from .brachistochrone import brachistochrone, brachistochrone_time, brachistochrone_trajectory, straight_line_time
    from .car import SEED_PANELS, CarParameters, electric_car, seed_pulse
    from .catalyst_mixing import CATALYST_MIXING_VALUE, catalyst_mixing
    from .double_integrator import (
        double_integrator,
        double_integrator_control,
        double_integrator_energy,
        min_time_double_integrator,
        minimum_time,
    )
    from .feasibility import double_integrator_feasibility
    from .goddard_rocket import GODDARD_ALTITUDE, goddard_guess, goddard_rocket
    from .oscillator import van_der_pol
    from .particle_steering import PARTICLE_STEERING_TIME, particle_steering
    from .pendulum import pendulum_swing_up
    from .robot_arm import ROBOT_ARM_TIME, robot_arm
    from .rocket_landing import ROCKET, rocket_landing
    from .unicycle import KEEP_OUT_ZONES, arch_guess, elastica_effort, obstacle_free_unicycle, unicycle_keep_out

__all__ = [
    "SEED_PANELS", "CarParameters", "electric_car", "seed_pulse", "van_der_pol",
    "double_integrator", "double_integrator_energy", "double_integrator_control",
    "brachistochrone", "brachistochrone_time", "brachistochrone_trajectory", "straight_line_time",
    "robot_arm", "ROBOT_ARM_TIME", "particle_steering", "PARTICLE_STEERING_TIME",
    "goddard_rocket", "goddard_guess", "GODDARD_ALTITUDE", "catalyst_mixing", "CATALYST_MIXING_VALUE",
    "pendulum_swing_up", "obstacle_free_unicycle", "arch_guess", "elastica_effort",
    "double_integrator_feasibility", "unicycle_keep_out", "KEEP_OUT_ZONES", "rocket_landing", "ROCKET",
    "min_time_double_integrator", "minimum_time",
]

#: The module of this package that defines each public name.
_SOURCES = {
    **dict.fromkeys(["brachistochrone", "brachistochrone_time", "brachistochrone_trajectory", "straight_line_time"],
                    "brachistochrone"),
    **dict.fromkeys(["SEED_PANELS", "CarParameters", "electric_car", "seed_pulse"], "car"),
    **dict.fromkeys(["CATALYST_MIXING_VALUE", "catalyst_mixing"], "catalyst_mixing"),
    **dict.fromkeys(["double_integrator", "double_integrator_control", "double_integrator_energy",
                     "min_time_double_integrator", "minimum_time"], "double_integrator"),
    "double_integrator_feasibility": "feasibility",
    **dict.fromkeys(["GODDARD_ALTITUDE", "goddard_guess", "goddard_rocket"], "goddard_rocket"),
    "van_der_pol": "oscillator",
    **dict.fromkeys(["PARTICLE_STEERING_TIME", "particle_steering"], "particle_steering"),
    "pendulum_swing_up": "pendulum",
    **dict.fromkeys(["ROBOT_ARM_TIME", "robot_arm"], "robot_arm"),
    **dict.fromkeys(["ROCKET", "rocket_landing"], "rocket_landing"),
    **dict.fromkeys(["KEEP_OUT_ZONES", "arch_guess", "elastica_effort", "obstacle_free_unicycle",
                     "unicycle_keep_out"], "unicycle"),
}


def __getattr__(name: str) -> Any:
    """The public name ``name``, imported from its module on first use and kept here afterwards."""
    if name not in _SOURCES:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(importlib.import_module(f".{_SOURCES[name]}", __name__), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    """The module's names, the public ones not imported yet included."""
    return sorted(set(globals()) | set(__all__))


class _Models(types.ModuleType):
    """This package's class: a submodule named like the builder it defines (``brachistochrone``, ``robot_arm``, ...)
    leaves the builder, not itself, as the package's attribute when it is first imported.

    The import system binds a submodule to its package's attribute of the same name once it has run; an eager
    ``from .robot_arm import robot_arm`` rebound the name to the function straight after, which a name imported
    on first use cannot do.
    """

    def __setattr__(self, name: str, value: Any) -> None:
        if isinstance(value, types.ModuleType) and _SOURCES.get(name) == name:
            value = getattr(value, name)
        super().__setattr__(name, value)


sys.modules[__name__].__class__ = _Models
