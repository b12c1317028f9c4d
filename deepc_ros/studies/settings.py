# SPDX-FileCopyrightText: 2026 deepc_ros developers
# SPDX-License-Identifier: BSD-3-Clause
"""A study's settings: :class:`StudyConfig` and its YAML reader.

A study runs scenarios x methods over closed-loop days; :func:`load_study_config` reads one from
a YAML file (keys as in :class:`StudyConfig`) with overrides.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from deepc_ros.config import (SCENARIOS, STEPS_PER_DAY, ConfigError, PlantConfig, build,
                              check_scenario)
from deepc_ros.control.settings import METHODS, ControllerConfig, check_method
from deepc_ros.ros.params import load_yaml

__all__ = ["StudyConfig", "load_study_config"]


@dataclass(frozen=True)
class StudyConfig:
    """The offline study: scenarios x methods over a number of closed-loop days.

    Attributes
    ----------
    days : float
        Closed-loop days after the identification.
    seed : int
        Seed of the study.
    methods : tuple of str
        Methods to run (registered names).
    scenarios : tuple of str
        Scenarios to run ("with_gains", "without_gains").
    settle_hours : float
        Hours left out at the start of the tracking KPIs.
    plant : PlantConfig
        The plant.
    controller : ControllerConfig
        The controller (its method is replaced by each of ``methods``).

    Raises
    ------
    ConfigError
        On construction, for a non-positive length, a settling time outside the run, or an
        unknown method or scenario.
    """

    days: float = 7.0
    seed: int = 0
    methods: tuple[str, ...] = METHODS
    scenarios: tuple[str, ...] = SCENARIOS
    settle_hours: float = 3.0
    plant: PlantConfig = field(default_factory=PlantConfig)
    controller: ControllerConfig = field(default_factory=ControllerConfig)

    def __post_init__(self) -> None:
        if self.days <= 0:
            raise ConfigError(f"days={self.days}: expected > 0")
        if self.settle_hours < 0 or self.settle_hours >= self.days * 24:
            raise ConfigError(f"settle_hours={self.settle_hours}: expected in [0, "
                              f"{self.days * 24}) h")
        for m in self.methods:
            check_method(m)
        for s in self.scenarios:
            check_scenario(s)
        if not self.methods or not self.scenarios:
            raise ConfigError("methods and scenarios must each name at least one entry")

    @property
    def control_steps(self) -> int:
        return int(round(self.days * STEPS_PER_DAY))


def load_study_config(path: str | Path | None = None, **overrides: Any) -> StudyConfig:
    """A study config from an optional YAML file (keys as in StudyConfig) plus overrides.

    Parameters
    ----------
    path : str, pathlib.Path or None, optional
        YAML file; None starts from the defaults.
    **overrides
        Top-level keys that replace the file's (None values are ignored).

    Returns
    -------
    StudyConfig
        The validated config.

    Raises
    ------
    ConfigError
        If the file is missing or malformed, or a value is invalid.
    """
    data: dict[str, Any] = load_yaml(path) if path else {}
    source = str(path) if path else "<defaults>"
    data.update({k: v for k, v in overrides.items() if v is not None})
    return build(StudyConfig, data, source)
