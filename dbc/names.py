"""Names of the messages and signals of the DBC, for code that refers to them.

Only names live here, never an ID, a layout or a scale; ``tests/test_dbc_codec.py`` checks
that these are exactly the DBC's, so a renamed signal fails a test instead of a run.
"""

from __future__ import annotations

from typing import Final


class WheelSpeed:
    MESSAGE: Final = "WheelSpeed"
    COUNTER: Final = "WheelSpeed_Counter"
    WHEEL_ANGULAR_SPEED: Final = "WheelAngularSpeed"
    VEHICLE_SPEED: Final = "VehicleSpeed"


class DriverBrakeDemand:
    MESSAGE: Final = "DriverBrakeDemand"
    COUNTER: Final = "DriverBrakeDemand_Counter"
    PEDAL_APPLIED: Final = "PedalApplied"
    PEDAL_TORQUE_DEMAND: Final = "PedalTorqueDemand"


class BrakeTorqueCmd:
    MESSAGE: Final = "BrakeTorqueCmd"
    COUNTER: Final = "BrakeTorqueCmd_Counter"
    ABS_ACTIVE: Final = "AbsActive"
    TORQUE_REQUEST: Final = "TorqueRequest"


class AbsStatus:
    MESSAGE: Final = "AbsStatus"
    ABS_STATE: Final = "AbsState"
    SURFACE_CLASS: Final = "SurfaceClass"
    FAULT_CODE: Final = "FaultCode"
    SLIP_ESTIMATE: Final = "SlipEstimate"
    Z0_IN_USE: Final = "Z0InUse"
    FRICTION_ESTIMATE: Final = "FrictionEstimate"
    ERROR_COUNT_TOTAL: Final = "ErrorCountTotal"


class AbsErrorCounters:
    MESSAGE: Final = "AbsErrorCounters"
    WHEEL_SPEED_CRC_ERRORS: Final = "WheelSpeedCrcErrors"
    WHEEL_SPEED_COUNTER_ERRORS: Final = "WheelSpeedCounterErrors"
    WHEEL_SPEED_LENGTH_ERRORS: Final = "WheelSpeedLengthErrors"
    WHEEL_SPEED_TIMEOUTS: Final = "WheelSpeedTimeouts"
    WHEEL_SPEED_IMPLAUSIBLE: Final = "WheelSpeedImplausible"
    PEDAL_ERRORS: Final = "PedalErrors"
    PEDAL_TIMEOUTS: Final = "PedalTimeouts"
    FAULT_ENTRIES: Final = "FaultEntries"


class PlantTruthKinematics:
    MESSAGE: Final = "PlantTruthKinematics"
    SIM_TIME: Final = "SimTime"
    DISTANCE: Final = "Distance"
    SURFACE: Final = "Surface"
    RUN_STATE: Final = "RunState"


class PlantTruthTyre:
    MESSAGE: Final = "PlantTruthTyre"
    TRUE_SLIP: Final = "TrueSlip"
    APPLIED_TORQUE: Final = "AppliedTorque"
    FRICTION: Final = "Friction"
    VEHICLE_DECEL: Final = "VehicleDecel"


ALL_MESSAGES: Final = (
    WheelSpeed,
    DriverBrakeDemand,
    BrakeTorqueCmd,
    AbsStatus,
    AbsErrorCounters,
    PlantTruthKinematics,
    PlantTruthTyre,
)
