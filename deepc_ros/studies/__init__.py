# SPDX-FileCopyrightText: 2026 deepc_ros developers
# SPDX-License-Identifier: BSD-3-Clause
"""Offline studies: the paper's study, the Monte-Carlo study, offset experiments and figures.

Names are re-exported lazily (PEP 562), so ``import deepc_ros.studies`` loads neither the
simulation nor matplotlib. Only ``plots`` and ``montecarlo_report`` import matplotlib; the
study modules import them when figures are written.

Modules
-------
study
    ``run_study``: scenarios x methods closed-loop runs, KPI table and findings.
montecarlo
    ``run_montecarlo``: seeds x plant variations x forecast errors, verdicts with intervals.
montecarlo_report
    Figures and the Markdown report of a Monte-Carlo result.
statistics
    Confidence intervals and ratios of Monte-Carlo results.
offset
    Steady-state offset experiments (variant models, controllers and plants).
plots
    Figures of a study (matplotlib).
coupled
    ``run_coupled_study``: centralized / decentralized / distributed control of coupled zones
    over the coupling, with gap closures and the expected-shape checks.
markdown
    Markdown blocks (tables, headings, paragraphs, images) of the reports, also used by bench/.
"""
from __future__ import annotations

from deepc_ros._lazy import lazy_loader

# public name -> the module of this package that defines it
_EXPORTS = {
    **dict.fromkeys(["run_study"], "study"),
    **dict.fromkeys(["MonteCarloConfig", "run_montecarlo"], "montecarlo"),
    **dict.fromkeys(["CoupledStudyConfig", "run_coupled_study"], "coupled"),
}

__all__ = sorted(_EXPORTS)
__getattr__, __dir__ = lazy_loader(__name__, _EXPORTS)
