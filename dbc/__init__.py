"""The wire contract: the DBC file and a typed codec around it (installed as ``abs_dbc``).

``abs_dbc.DBC_PATH`` is the DBC file itself, for ``candump vcan0 | cantools decode <path>``.

Nothing is loaded at import: each name below comes from its module when first used (PEP 562),
so that importing :mod:`abs_dbc.errors` — the project's exception root, which every package
imports, the firmware too — does not bring in cantools and the codec.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING

if TYPE_CHECKING:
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

#: Each public name and the module it comes from.
_MODULE_OF = {
    **dict.fromkeys(("DBC_PATH", "Codec", "MessageCodec", "MessageSpec", "SignalSpec",
                     "default_codec", "load_database"), "codec"),
    "CounterMonitor": "e2e",
    **dict.fromkeys(("AbsBenchError", "AbsDbcError", "BusOpenError", "DatabaseError",
                     "SignalValueError", "UnknownMessageError"), "errors"),
    "Frame": "frame",
    "RxFrame": "rx",
    "RxStatus": "rx",
}


def __getattr__(name: str) -> object:
    module = _MODULE_OF.get(name)
    if module is None:  # a submodule (``from abs_dbc import e2e``) is imported by Python itself
        raise AttributeError(f"module 'abs_dbc' has no attribute {name!r}")
    return getattr(importlib.import_module(f"abs_dbc.{module}"), name)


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
