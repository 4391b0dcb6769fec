"""The front axle's yaw-moment build-up delay: a policy of a layout with a channel per front wheel.

On split friction the two front wheels' brake forces differ by μ_H/μ_L and yaw the car toward the
high side faster than a driver can steer. So a front wheel's torque may exceed the other front
wheel's last command only by an allowance that starts at ``gma_base_dnm`` and grows by
``gma_rate_dnm_per_ms`` from the tick the first front wheel found its road's limit (its channel's
:meth:`~abs_ecu.policies.EntryPolicy.entered`): the high-μ wheel's torque, and the yaw moment,
build up at that rate while the driver counter-steers. On a uniform road the two commands are
alike and the window never binds. ``MuSplit`` on the bus says when it holds a wheel back.

The front wheels are corners 0 and 1, each the first corner of channel 0 and 1. A layout
without them (the quarter car's one channel) has the delay disabled: its window is the demand.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING

from abs_ecu.snapshot import state_fields

if TYPE_CHECKING:
    from abs_ecu.core import EcuCore

#: The front wheels' corners (and channels).
FRONT = (0, 1)


@dataclass(slots=True)
class YawDelayState:
    """The delay's memory (C widths in the comments)."""

    allowance_dnm: int = 0  # uint16: the front wheels' allowed difference [0.1 N·m]
    held: list[int] = field(default_factory=lambda: [0, 0])  # uint8 × 2: held back this tick

    C_SIZE_BYTES = 2 + 2


class YawMomentDelay:
    """The front axle's yaw-moment window (module docstring).

    Parameters
    ----------
    base_dnm : int >= 0 [0.1 N·m]
        The allowance at the entry into ACTIVE.
    rate_per_tick : int >= 0 [0.1 N·m per tick]
    torque_max_dnm : int > 0 [0.1 N·m]
        The allowance's top.
    enabled : bool
        False: the window is the demand (a layout without two front channels).
    """

    state_c_size_bytes = YawDelayState.C_SIZE_BYTES

    def __init__(self, base_dnm: int, rate_per_tick: int, torque_max_dnm: int,
                 enabled: bool = True) -> None:
        self.base_dnm = base_dnm
        self.rate_per_tick = rate_per_tick
        self.torque_max_dnm = torque_max_dnm
        self.enabled = enabled
        self.state = YawDelayState()

    @classmethod
    def disabled(cls) -> YawMomentDelay:
        return cls(0, 0, 0, enabled=False)

    def snapshot(self, prefix: str) -> dict[str, int]:
        return state_fields(prefix, self.state)

    def reset(self) -> None:
        """Entry into ACTIVE: the allowance starts again from its base."""
        if self.enabled:
            self.state.allowance_dnm = self.base_dnm
            self.state.held = [0, 0]

    def limits(self, core: EcuCore, demand: list[int]) -> list[int]:
        """Each corner's torque window top this tick: the demand, the front wheels' within the
        other's last command plus the allowance.

        Notes
        -----
        Scaling and overflow: uint16 command + allowance ≤ 2·65535 (int32), min with the demand.
        """
        limits = list(demand)
        if not self.enabled:
            return limits
        s = self.state
        entry = core.entry
        if entry.entered(FRONT[0]) or entry.entered(FRONT[1]):
            # The allowance grows from when the first front wheel found its road's limit.
            s.allowance_dnm = min(self.torque_max_dnm, s.allowance_dnm + self.rate_per_tick)
        for i, other in ((FRONT[0], FRONT[1]), (FRONT[1], FRONT[0])):
            # Only a wheel that has found its road's limit sets the other's: before either has,
            # both pass the driver's demand through and their commands are the same anyway.
            if entry.entered(other):
                limits[i] = min(limits[i], core.commands_dnm[other] + s.allowance_dnm)
        return limits

    def held(self, core: EcuCore, torques: list[int], limits: list[int],
             demand: list[int]) -> int:
        """After the channels: which front wheel the window held back; returns MuSplit."""
        if not self.enabled:
            return 0
        mu_split = 0
        for i in FRONT:
            held = 1 if torques[i] >= limits[i] and limits[i] < demand[i] else 0
            self.state.held[i] = held
            mu_split |= held
        return mu_split
