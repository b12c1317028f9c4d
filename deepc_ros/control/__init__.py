# SPDX-FileCopyrightText: 2026 deepc_ros developers
# SPDX-License-Identifier: BSD-3-Clause
"""Control core of deepc_ros: data model, predictors of ARX-MPC and OP/BL/IV DeePC, QPs, controller.

No ROS, no plotting. Names are re-exported lazily (PEP 562): ``from deepc_ros.control import
ClosedLoopController`` imports only what that class needs. ``__all__`` lists what a user of the
core needs; the predictors, lifted forms and helpers are in their modules below.

Modules
-------
hankel
    Block-Hankel matrices (eq. Hu, Hy, extH) and the index alignment of their blocks.
identification
    Excitation signal, persistency-of-excitation check, normalisation, ``IdentificationData``.
arx
    ARX model and ARX-MPC predictor (eq. arx1, arxBook, refmpc).
instrumental
    IV DeePC predictor (eq. iv2b).
projection
    OP DeePC (Method 1) predictor, the IV predictor under an output weight.
bilevel
    BL DeePC predictor (eq. bilevel, bleps) with the inner problem condensed.
predictor
    ``LinearPredictor`` y = F p + G u and its tracking cost.
qp
    The condensed box-constrained QP, solved with OSQP.
lifted
    The lifted forms with g as a decision variable (eq. deepc, ivorig, bilevel, Kmatrix).
robust
    Robust BL with a box uncertainty set of the forecast.
offset
    Constant column in the data and the offset-free disturbance estimate.
model
    ``DataModel``: normalised identification data and what is built from it once.
controller
    ``ClosedLoopController`` (identification, then receding horizon) and ``build_qp``.
reference
    Day/night set-point schedule.
faults
    Fault handling without ROS: ``StepSync`` and ``FaultGuard``.
multizone
    Controllers of coupled zones: centralized, decentralized, distributed (one exchange of plans
    or Jacobi rounds, optionally cooperative) and the true-model oracle.
"""
from __future__ import annotations

from deepc_ros._lazy import lazy_loader

# public name -> the module of this package that defines it
_EXPORTS = {
    **dict.fromkeys(["DataBlocks", "hankel"], "hankel"),
    **dict.fromkeys(["IdentificationData", "IdentificationError", "Normalizer",
                     "excitation_signal"], "identification"),
    **dict.fromkeys(["ArxModel", "fit_arx", "arx_predictor"], "arx"),
    **dict.fromkeys(["iv_predictor"], "instrumental"),
    **dict.fromkeys(["op_predictor"], "projection"),
    **dict.fromkeys(["bl_predictor"], "bilevel"),
    **dict.fromkeys(["LinearPredictor"], "predictor"),
    **dict.fromkeys(["CondensedQP", "QPSolution"], "qp"),
    **dict.fromkeys(["LiftedBL", "LiftedIV", "LiftedOP"], "lifted"),
    **dict.fromkeys(["RobustBLQP"], "robust"),
    **dict.fromkeys(["OffsetQP"], "offset"),
    **dict.fromkeys(["DataModel"], "model"),
    **dict.fromkeys(["ClosedLoopController", "QPSolver", "StepStatus", "build_qp"], "controller"),
    **dict.fromkeys(["setpoint"], "reference"),
    **dict.fromkeys(["BurstLog", "FaultGuard", "StepSync"], "faults"),
    **dict.fromkeys(["ArchitectureConfig", "CoupledController", "OracleController"], "multizone"),
}

# What a user of the core needs; the other names above stay importable from here (and from their
# modules) for the package's own layers and tests.
__all__ = ["ClosedLoopController", "StepStatus", "DataModel", "IdentificationData",
           "IdentificationError", "excitation_signal", "LinearPredictor", "CondensedQP",
           "QPSolution", "setpoint", "FaultGuard", "StepSync"]
__getattr__, __dir__ = lazy_loader(__name__, _EXPORTS)
