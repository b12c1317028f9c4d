"""Simulation of the paper's building and of the closed loop, without ROS.

Names are re-exported lazily (PEP 562).

Modules
-------
building
    The three-state building of eq. buildEq - buildC, its weather and measurement noise.
loop
    ``run_closed_loop``: identification plus closed-loop steps of one controller and plant.
forecast
    Seeded forecast errors and a plant whose forecasts carry them (Monte-Carlo study).
weather
    Ambient temperature and solar radiation from a TMY3 or EPW file (pvlib's readers).
gains
    The internal gains' office schedule, for both kinds of weather.
commands
    ``CommandGate``: which heating commands the plant applies, and why the others are not.
"""
from __future__ import annotations

import importlib
from typing import Any

# public name -> the module of this package that defines it
_EXPORTS = {
    **dict.fromkeys(['BuildingPlant', 'StepOutput', 'disturbance_profile', 'equilibrium'], 'building'),
    **dict.fromkeys(['Trajectory', 'run_closed_loop'], 'loop'),
    **dict.fromkeys(['ForecastErrorConfig', 'ForecastErrorPlant', 'forecast_errors'], 'forecast'),
    **dict.fromkeys(['CommandGate'], 'commands'),
    **dict.fromkeys(['internal_gains'], 'gains'),
}

__all__ = sorted(_EXPORTS)


def __getattr__(name: str) -> Any:
    # PEP 562: import the defining module on first use, so that importing the package stays cheap.
    module = _EXPORTS.get(name)
    if module is None:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(importlib.import_module(f"{__name__}.{module}"), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))
