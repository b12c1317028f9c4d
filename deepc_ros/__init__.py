# SPDX-FileCopyrightText: 2026 deepc_ros developers
# SPDX-License-Identifier: BSD-3-Clause
"""deepc_ros: data-driven predictive control of buildings (ARX-MPC, OP/BL/IV DeePC), ROS 2 nodes.

The Python API: the few names a closed loop needs, loaded lazily (PEP 562), so that
``import deepc_ros`` imports no numpy, OSQP or rclpy until a name is used::

    from deepc_ros import BuildingPlant, ClosedLoopController, ControllerConfig, PlantConfig

========================  ====================================================================
name                      what it is
========================  ====================================================================
``ControllerConfig``      method, horizons, bounds, identification experiment, fault limits
``PlantConfig``           the simulated building: scenario, seed, noise, weather
``ConfigError``           raised for a bad value, naming it and the allowed range
``ClosedLoopController``  identification, then receding-horizon control; ``step(k, y, w)``
``IdentificationData``    a logged experiment (u, w, y) to build a controller from
``excitation_signal``     the identification experiment's input signal
``BuildingPlant``         the paper's 3rd-order zone model with its weather and noise
``run_closed_loop``       identification plus closed-loop steps of one controller and plant
``Trajectory``            the log of every step of :func:`run_closed_loop`
``rmse``, ``summarize``   the paper's KPIs (and the building-control ones)
========================  ====================================================================

Everything else lives in the subpackages by role, in layers (docs/api.md): ``deepc_ros.control``
(the ROS-free core) and ``deepc_ros.sim`` (plant and loop) on the base settings
(``deepc_ros.config``); ``deepc_ros.ros`` (what nodes and tools agree on, without rclpy);
``deepc_ros.studies`` and ``deepc_ros.bags``; and ``deepc_ros.nodes`` (the ROS 2 nodes).
"""
import os as _os

from deepc_ros._lazy import lazy_loader as _lazy_loader

__version__ = "0.1.0"

# One BLAS thread unless the user says otherwise (set before numpy is first imported, which the
# console scripts and nodes do through this package). The matrices here are small, and on a busy
# 2-core machine (the three nodes of the loop, or other jobs) OpenBLAS's spinning threads made
# the one-off builds ~100x slower: DataModel + OP QP at T = 720 took 6.3 s instead of 0.05 s.
_os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

# public name -> the module of this package that defines it
_EXPORTS = {
    **dict.fromkeys(["PlantConfig", "ConfigError"], "config"),
    **dict.fromkeys(["ControllerConfig"], "control.settings"),
    **dict.fromkeys(["ClosedLoopController"], "control.controller"),
    **dict.fromkeys(["IdentificationData", "excitation_signal"], "control.identification"),
    **dict.fromkeys(["BuildingPlant"], "sim.building"),
    **dict.fromkeys(["Trajectory", "run_closed_loop"], "sim.loop"),
    **dict.fromkeys(["rmse", "summarize"], "metrics"),
}

__all__ = sorted(_EXPORTS)
__getattr__, __dir__ = _lazy_loader(__name__, _EXPORTS)
