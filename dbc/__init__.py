"""The wire contract: the DBC file and a typed codec around it (installed as ``abs_dbc``).

``abs_dbc.DBC_PATH`` is the DBC file itself, for ``candump vcan0 | cantools decode <path>``.
"""

from abs_dbc.codec import (
    DBC_PATH,
    Codec,
    MessageCodec,
    MessageSpec,
    SignalSpec,
    default_codec,
    load_database,
)
from abs_dbc.e2e import CounterMonitor
from abs_dbc.errors import (
    AbsBenchError,
    AbsDbcError,
    BusOpenError,
    DatabaseError,
    SignalValueError,
    UnknownMessageError,
)
from abs_dbc.frame import Frame
from abs_dbc.rx import RxFrame, RxStatus

__all__ = [
    "DBC_PATH",
    "AbsBenchError",
    "AbsDbcError",
    "BusOpenError",
    "Codec",
    "CounterMonitor",
    "DatabaseError",
    "Frame",
    "MessageCodec",
    "MessageSpec",
    "RxFrame",
    "RxStatus",
    "SignalSpec",
    "SignalValueError",
    "UnknownMessageError",
    "default_codec",
    "load_database",
]
