"""The interfaces of the core's policies: what a vehicle's channel set composes the core from.

:class:`~abs_ecu.core.EcuCore` runs one tick for every vehicle; what differs between vehicles
is which object fills each of these roles (:mod:`abs_ecu.channel_sets`):

* a :class:`SpeedSource`: the vehicle's speed and each corner's slip (measured,
  :class:`abs_ecu.speed_source.MeasuredSpeed`; estimated from the wheels and the inertial
  sensor, :class:`abs_ecu.speed_source.EstimatedSpeed`);
* an :class:`EntryPolicy`: how each brake channel enters and runs its ABS cycle (the first
  build, :class:`abs_ecu.first_build.FirstBuildEntry`; the pass-through cycle,
  :class:`abs_ecu.pass_through.PassThroughEntry`);
* a :class:`SlipTargetObserver`: what feeds the slip targets' votes (the vehicle friction
  estimate, :class:`abs_ecu.slip_target.FrictionVotes`; each wheel's torque balance,
  :class:`abs_ecu.wheel_friction.TorqueBalance`).

Each owns its state record (with ``C_SIZE_BYTES``) and reads the rest of the tick from the core
it is handed. The C firmware has the same three interfaces as structs of function pointers
(``ecu/c/abs_core.h``); ``c_member`` names a policy's member of the C state's union (empty: it
has no state).
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Sequence
from typing import TYPE_CHECKING, ClassVar

if TYPE_CHECKING:
    from abs_ecu.core import EcuCore
    from abs_ecu.friction import FrictionEstimate


class Policy:
    """What every policy offers besides its role: its C state member, size and snapshot."""

    c_member: ClassVar[str] = ""
    #: Bytes of its state as an MCU holds it (C struct widths, no padding).
    state_c_size_bytes = 0

    def snapshot(self, prefix: str) -> dict[str, int]:
        """Every state field as an int, under the C struct's names below ``prefix``."""
        return {}


class SpeedSource(Policy, ABC):
    """The vehicle's speed and each corner's slip, each tick."""

    @abstractmethod
    def step(self, core: EcuCore, accepted: bool, elapsed_ticks: int, braking: bool) -> int:
        """One tick after the supervision: the speed [mm/s]; writes ``core.slips``.

        ``accepted``: the tick's wheel-speed sample was accepted; ``elapsed_ticks``: the
        control ticks since the last one (1 + the frames the supervision counted as lost
        before this one); ``braking``: the driver brakes (PedalApplied and a demand).
        """

    @abstractmethod
    def v_mm_s(self, core: EcuCore) -> int:
        """The speed now [mm/s] (between ticks: for the watchdog's transition)."""

    @property
    def accel_mm_s2(self) -> int:
        """The vehicle's acceleration as the source knows it [mm/s²] (0: not estimated)."""
        return 0

    @property
    def rear_axle_released(self) -> bool:
        """The source has the rear axle released this tick to measure the speed with it (its
        channels then command 0 and are held; :mod:`abs_ecu.reference_axle`)."""
        return False

    def reference_fields(self) -> tuple[int, int, int]:
        """How the speed is known: the DBC's RefSpeedState, its age [ticks] and the deceleration
        it follows [mm/s²] (zeros for a measured speed)."""
        return 0, 0, 0


class EntryPolicy(Policy, ABC):
    """How each brake channel runs its ABS cycle in ACTIVE."""

    def reset(self, core: EcuCore, limits: list[int]) -> None:
        """Entry into ACTIVE: a new ABS cycle (``limits``: each corner's torque window top)."""

    @abstractmethod
    def step(self, core: EcuCore, channel: int, wheels: tuple[int, ...], slip_q15: int,
             target_q15: int, v_mm_s: int, limit_dnm: int,
             estimate: FrictionEstimate) -> tuple[int, bool]:
        """One ACTIVE tick of a channel: (its torque within [0, limit], under slip control)."""

    @abstractmethod
    def controlled(self, channel: int) -> bool:
        """The channel is under slip control (not passing the driver's demand through)."""

    @abstractmethod
    def entered(self, channel: int) -> bool:
        """The channel has found its road's limit in this ABS cycle."""


class SlipTargetObserver(Policy, ABC):
    """What the slip targets' selectors vote with."""

    def reset(self, core: EcuCore) -> None:
        """Entry into ACTIVE (a new stop)."""

    def begin_tick(self, core: EcuCore) -> None:
        """Every tick, after the mode transition, before the channels."""

    @abstractmethod
    def observe(self, core: EcuCore, targets: list[int]) -> None:
        """The end of an ACTIVE tick: ``targets`` are the tick's slip targets per corner."""

    def end_tick(self, core: EcuCore, torques: list[int]) -> None:
        """Every tick, once the commands per corner are known."""

    def take_applied(self, core: EcuCore, torques_dnm: Sequence[int]) -> None:
        """After the tick: the torque each corner's brake applies at its end, as the ECU's
        valve control models it [0.1 N·m] (a hydraulic modulator's; nothing else calls it),
        for an observer that would otherwise model it from the commands."""

    def wheel_mu_q14(self, corner: int) -> int:
        """The corner's own friction estimate, Q14 (0: none)."""
        return 0
