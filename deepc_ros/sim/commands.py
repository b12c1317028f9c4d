# SPDX-FileCopyrightText: 2026 deepc_ros developers
# SPDX-License-Identifier: BSD-3-Clause
"""Which heating commands the plant applies: only the one meant for the step it is waiting for.

Anyone on the ROS domain can publish on the command topic (docs/failure_behaviour.md states the
trust model). The plant therefore applies a command only if it is the answer to the step it
waits for and could have come from its controller:

* its ``step`` is the waiting step (an earlier step is *late*, a later one *ahead*): a command
  is never applied to another step, so a stray or delayed message cannot shift the pairing of
  steps and commands; the waiting step's own command is *late* too when it comes after the
  plant's deadline for it (realtime: ``command_deadline``, the node layer tells);
* its stamp is that step's simulated time (``step * dt``), the stamp the controller writes;
* its power is finite and inside the actuator's range ``[u_min, u_max]`` W (the heater's
  limits, plant parameters): a controller never commands outside them, so a value outside is
  not a command of this loop;
* it comes from the publisher the plant pairs with (the node layer decides which one, from the
  ROS graph): anything else is *foreign*.

Every rejected command is counted by reason; nothing rejected reaches the building. The checks
run in the order above after the source check, and a command is counted once, under the first
reason that applies.
"""
from __future__ import annotations

import math
from typing import Dict, Optional, Tuple

from deepc_ros.config import DT_S, ConfigError

__all__ = ["REASONS", "CommandGate"]

#: Why a command was not applied, in the order the checks run.
REASONS: Tuple[str, ...] = ("foreign", "not_waiting", "late", "ahead", "wrong_stamp", "not_finite",
                            "out_of_range")


class CommandGate:
    """Decide whether a heating command is applied, and count what is not.

    Parameters
    ----------
    u_min : float
        Lowest power the actuator takes [W].
    u_max : float
        Highest power the actuator takes [W].
    dt_s : float
        Step length [s]; a command for step k must carry the stamp ``k * dt_s``.

    Raises
    ------
    ConfigError
        If the range is empty or not finite, or ``dt_s`` is not positive.
    """

    def __init__(self, u_min: float = 0.0, u_max: float = 600.0, dt_s: float = DT_S) -> None:
        if not (math.isfinite(u_min) and math.isfinite(u_max) and u_min < u_max):
            raise ConfigError(f"actuator range [{u_min}, {u_max}] W: expected finite u_min < u_max")
        if not dt_s > 0:
            raise ConfigError(f"dt_s={dt_s}: expected a step length > 0 s")
        self.u_min, self.u_max = float(u_min), float(u_max)
        self._ns_per_step = int(round(dt_s * 1e9))
        #: Rejected commands by reason (every reason of :data:`REASONS`, zeros included).
        self.rejected: Dict[str, int] = dict.fromkeys(REASONS, 0)
        #: Commands applied.
        self.accepted = 0

    @property
    def rejected_total(self) -> int:
        """All rejected commands."""
        return sum(self.rejected.values())

    def problem(self, waiting_step: Optional[int], step: int, stamp_ns: int, power_w: float,
                foreign: bool = False, past_deadline: bool = False) -> Optional[str]:
        """The reason a command is not applied, or None if it is; counts either way.

        Parameters
        ----------
        waiting_step : int or None
            The step whose command the plant waits for (None: none is waiting).
        step : int
            The command's step index.
        stamp_ns : int
            The command's header stamp in nanoseconds.
        power_w : float
            The commanded power [W].
        foreign : bool
            True if the command came from a publisher other than the one the plant pairs with.
        past_deadline : bool
            True if it came after the waiting step's deadline: a command for that step is then
            late.

        Returns
        -------
        str or None
            One of :data:`REASONS`, or None for a command to apply.
        """
        reason = self._reason(waiting_step, int(step), int(stamp_ns), float(power_w), foreign,
                              past_deadline)
        if reason is None:
            self.accepted += 1
        else:
            self.rejected[reason] += 1
        return reason

    def _reason(self, waiting: Optional[int], step: int, stamp_ns: int, power: float,
                foreign: bool, past_deadline: bool) -> Optional[str]:
        if foreign:
            return "foreign"
        if waiting is None:
            return "not_waiting"
        if step < waiting or (step == waiting and past_deadline):
            return "late"
        if step > waiting:
            return "ahead"
        if stamp_ns != step * self._ns_per_step:
            return "wrong_stamp"
        if not math.isfinite(power):
            return "not_finite"
        if not self.u_min <= power <= self.u_max:
            return "out_of_range"
        return None
