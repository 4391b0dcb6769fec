"""Integer codes of the four-wheel firmware, mirroring the DBC's four-wheel value tables.

As :mod:`abs_ecu.codes` does for the quarter car: the core works on plain integers, the tables of
``AbsStatus4W`` (AbsState4W, FaultCode4W, RefSpeedState) are mirrored here as
:class:`enum.IntEnum`, and ``tests/ecu/test_app.py`` checks them against the DBC name for
name and value for value. The fault codes 0–10 mean what they mean for the quarter car (the
wheel-speed ones now for the four-wheel frame); 11–15 are the inertial sensor's.
"""

from __future__ import annotations

import enum


class FaultCode4W(enum.IntEnum):
    """DBC ``AbsStatus4W.FaultCode4W``."""

    NONE = 0
    WHEEL_SPEED_TIMEOUT = 1
    WHEEL_SPEED_CRC = 2
    WHEEL_SPEED_COUNTER = 3
    WHEEL_SPEED_LENGTH = 4
    WHEEL_SPEED_IMPLAUSIBLE = 5
    PEDAL_TIMEOUT = 6
    PEDAL_CRC = 7
    PEDAL_COUNTER = 8
    PEDAL_LENGTH = 9
    PEDAL_IMPLAUSIBLE = 10
    INERTIAL_TIMEOUT = 11
    INERTIAL_CRC = 12
    INERTIAL_COUNTER = 13
    INERTIAL_LENGTH = 14
    INERTIAL_IMPLAUSIBLE = 15


class RefSpeedState(enum.IntEnum):
    """DBC ``AbsStatus4W.RefSpeedState``: how the reference speed is known."""

    INVALID = 0
    WHEELS = 1
    FUSED = 2
    EXTRAPOLATED = 3


#: Faults only a power cycle clears (plausibility: a defective sensor, not a disturbed bus).
LATCHED_FAULTS_4W = frozenset({FaultCode4W.WHEEL_SPEED_IMPLAUSIBLE, FaultCode4W.PEDAL_IMPLAUSIBLE,
                               FaultCode4W.INERTIAL_IMPLAUSIBLE})
