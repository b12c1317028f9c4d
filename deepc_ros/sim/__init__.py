# SPDX-FileCopyrightText: 2026 deepc_ros developers
# SPDX-License-Identifier: BSD-3-Clause
"""Simulation of the paper's building and of the closed loop, without ROS.

Names are re-exported lazily (PEP 562).

Modules
-------
building
    The three-state building of eq. buildEq - buildC, its weather and measurement noise.
loop
    ``run_closed_loop``: identification plus closed-loop steps of one controller and plant.
oracle
    ``ZoneOracle``: MPC with the plant's true model, state and disturbances (the lower bound).
forecast
    Seeded forecast errors and a plant whose forecasts carry them (Monte-Carlo study).
weather
    Ambient temperature and solar radiation from a TMY3 or EPW file (pvlib's readers).
gains
    The internal gains' office schedule, for both kinds of weather.
coupled
    The building of N thermally coupled zones (exact zero-order hold of the stacked system).
coupled_loop
    The coupled building's identification experiment, closed loop and KPIs.
commands
    ``CommandGate``: which heating commands the plant applies, and why the others are not.
"""
from __future__ import annotations

from deepc_ros._lazy import lazy_loader

# public name -> the module of this package that defines it
_EXPORTS = {
    **dict.fromkeys(["BuildingPlant", "StepOutput", "disturbance_profile", "equilibrium"],
                    "building"),
    **dict.fromkeys(["Trajectory", "run_closed_loop"], "loop"),
    **dict.fromkeys(["ZoneOracle"], "oracle"),
    **dict.fromkeys(["ForecastErrorConfig", "ForecastErrorPlant", "forecast_errors"], "forecast"),
    **dict.fromkeys(["CommandGate"], "commands"),
    **dict.fromkeys(["CoupledBuilding", "CoupledConfig", "coupled_matrices"], "coupled"),
    **dict.fromkeys(["coupled_kpis", "identify", "run_controller"], "coupled_loop"),
    **dict.fromkeys(["internal_gains"], "gains"),
}

__all__ = sorted(_EXPORTS)
__getattr__, __dir__ = lazy_loader(__name__, _EXPORTS)
