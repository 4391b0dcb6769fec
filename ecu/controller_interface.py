"""What the core hands every slip controller each tick, and what it asks of one.

Every control law of the firmware (:mod:`abs_ecu.variants` lists them) is a
:class:`SlipController`: built from the calibration, the tick and its own settings (a
:class:`~abs_ecu.settings.ControllerSettings` subclass it names as ``settings_type``), it maps
one tick's :class:`ControlInputs` to a brake torque in 0.1 N·m inside the window
[0, min(T_max, driver demand)], on integers only. The inputs are what every law needs — slip,
vehicle speed, the torque window — and the friction estimator's published estimate
(:class:`~abs_ecu.friction.FrictionEstimate`), which a law may read or ignore: the FLC-VZLC
variants take their zero and μ̂ from it, PID and bang-bang nothing.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import ClassVar, Generic, TypeVar

from abs_ecu.calibration import Calibration
from abs_ecu.errors import ConfigurationError, SettingsError
from abs_ecu.friction import FrictionEstimate
from abs_ecu.settings import ControllerSettings

S = TypeVar("S", bound=ControllerSettings)


@dataclass(frozen=True, slots=True)
class ControlInputs:
    """One tick's inputs of a slip controller (integers only).

    Attributes
    ----------
    slip_q15 : int within [0, 32767], Q15
        Measured slip λ.
    v_mm_s : int >= 0 [mm/s]
        Vehicle speed.
    limit_dnm : int [0.1 N·m]
        The torque window's top, min(T_max, driver demand); a controller clamps it to
        [0, T_max] again, so any int is safe.
    friction : FrictionEstimate
        The friction estimator's estimate as of its last window (read-only for a controller).
    """

    slip_q15: int
    v_mm_s: int
    limit_dnm: int
    friction: FrictionEstimate


class SlipController(ABC, Generic[S]):
    """Base of every controller variant: the constructor signature and the step interface.

    Parameters
    ----------
    calibration : Calibration
    tick_us : int > 0 [µs]
    settings : S or None
        The variant's settings (``settings_type``); its defaults if None.

    Raises
    ------
    ConfigurationError
        ``tick_us <= 0``.
    SettingsError
        Settings of another variant's type.
    """

    #: The variant's ``--controller`` name.
    name: ClassVar[str]
    #: The variant's settings type.
    settings_type: ClassVar[type[ControllerSettings]]
    #: The core runs the first build (:mod:`abs_ecu.first_build`) before this law and starts
    #: it with :meth:`start_from`; False: the law builds the torque itself from the pre-fill.
    uses_first_build: ClassVar[bool] = True

    def __init__(self, calibration: Calibration, tick_us: int, settings: S | None = None) -> None:
        if tick_us <= 0:
            raise ConfigurationError(f"Expected tick_us > 0, but got {tick_us}.")
        if settings is not None and type(settings) is not self.settings_type:
            raise SettingsError(f"Expected {self.settings_type.__name__} for {self.name}, but "
                                f"got {type(settings).__name__}.")
        self.calibration = calibration
        self.tick_us = tick_us
        self.settings: S = settings if settings is not None else self._default_settings()

    def _default_settings(self) -> S:
        settings: S = self.settings_type()  # type: ignore[assignment]
        return settings

    @abstractmethod
    def reset(self, limit_dnm: int = 0) -> None:
        """Forget all state (entry into ACTIVE); start from the pre-fill within the window."""

    @abstractmethod
    def start_from(self, limit_dnm: int, torque_dnm: int) -> None:
        """Begin regulating from ``torque_dnm`` (the first build's last command), bumplessly.

        A fresh ABS cycle (as :meth:`reset`), except that the law's state is set as if it had
        been holding ``torque_dnm`` (clamped to [0, min(T_max, limit_dnm)]): its next output
        differs from it only by one tick's increment.
        """

    @abstractmethod
    def step(self, inputs: ControlInputs) -> int:
        """One tick → torque [0.1 N·m] within [0, min(T_max, inputs.limit_dnm)]."""

    @property
    def z0_in_use_q15(self) -> int:
        """The compensator's zero now in force (0 for variants without one)."""
        return 0

    @property
    @abstractmethod
    def state_c_size_bytes(self) -> int:
        """Bytes of the variant's state as an MCU holds it."""
