"""SecOC-style authentication of the control frames: truncated CMAC-AES-128 over a freshness value.

E2E protection (:mod:`abs_dbc.e2e`) catches corruption, not an attacker: its CRC and data IDs
are in the DBC, so anyone on the bus can build a frame that passes it. AUTOSAR's Secure Onboard
Communication (SecOC) adds a message authentication code computed with a key the attacker does
not have, over the payload and a **freshness value** that never repeats, so a forged frame does
not verify and a recorded one does not verify twice. This module is that protocol for the
contract's two control messages, with its layout read from the DBC (``dbc/abs_bench.dbc``:
``WheelSpeedSecured``, ``BrakeTorqueCmdSecured``, ``SecOCSyncRequest``, ``SecOCSyncResponse``);
the nodes' layers that use it are :mod:`abs_dbc.secoc_nodes`, the key file
:mod:`abs_dbc.secoc_keys`.

The secured frame (AUTOSAR SecOC profile 1's layout: 8 freshness bits and 24 MAC bits on the
wire) is the authentic frame unchanged, E2E CRC and counter included, with its authenticator
behind it::

    secured PDU = authentic PDU | freshness, low 8 bits | MAC, first 24 bits
    MAC         = CMAC-AES-128(key, data ID (16 bit) | authentic PDU | freshness (40 bit))
                  (the complete freshness; integers big-endian, as SecOC's data to authenticate)

    BrakeTorqueCmdSecured, 8 bytes (a classic frame):
      byte   0     1        2..3      4         5       6       7
            CRC  counter  torque    FV 7..0   MAC[0]  MAC[1]  MAC[2]
    WheelSpeedSecured, 12 bytes (CAN FD):
      byte   0     1        2..7      8         9       10      11
            CRC  counter  omega, v  FV 7..0   MAC[0]  MAC[1]  MAC[2]

The complete freshness value is kept in full by sender and receiver and only its low bits are
sent; the receiver puts the high bits back (:func:`freshness_after`, as SecOC's freshness value
manager does) and the MAC decides: a frame verifies only with the one freshness value it was
made for. The data ID is each secured message's ``SecOCDataId`` attribute, the complete
freshness length its ``SecOCFreshnessValueLength``; the truncated lengths are those of its
``<message>_Freshness`` and ``<message>_MAC`` signals.

**The key is a session's.** The frames are not MAC'd with the key in the key file (the master
key) but with a session key derived from it for one synchronisation (:func:`session_key`):
NIST SP 800-108's key derivation in counter mode with CMAC-AES-128 as its PRF, the label
``abs-can-bench SecOC session`` and as context the ECU's random nonce (its synchronisation
request) followed by the plant's (its response)::

    session key = CMAC-AES-128(master key, 00000001 | label | 00 | ECU nonce (6 bytes)
                               | plant nonce (5 bytes) | 00000080)      (one 128-bit block)

Both nonces are fresh random numbers, so no two sessions share a key, and a frame of one
session never verifies in another, whatever the freshness values: there is no stored counter
whose loss or rollback could make an old recording verify again. How the nonces are exchanged
is :mod:`abs_dbc.secoc_nodes`'s.

The CMAC is the ``cryptography`` package's (OpenSSL), its SP 800-108 KDF that package's
``KBKDFCMAC``; ``tests/dbc/test_secoc_protocol.py`` holds the CMAC to RFC 4493's test vectors and to
an independent construction from AES itself, and the KDF to its definition built from the CMAC.
"""

from __future__ import annotations

import functools
import hmac
from collections.abc import Callable
from dataclasses import dataclass
from typing import Final

from abs_dbc.codec import Codec, SignalSpec
from abs_dbc.errors import DatabaseError, SecOCError
from abs_dbc.frame import Frame

#: AES-128 key length [bytes].
KEY_BYTES: Final = 16
#: SecOC's data ID width [bit], big-endian at the start of the data to authenticate.
DATA_ID_BITS: Final = 16
#: Suffixes of a secured message's authenticator signals in the DBC.
FRESHNESS_SUFFIX: Final = "_Freshness"
MAC_SUFFIX: Final = "_MAC"


class Authenticator:
    """CMAC-AES-128 under one key.

    The keyed CMAC context is set up once and copied per frame: a copy, update and finalize
    costs a fraction of a fresh context's key schedule (``python -m abs_bench.bench.secoc``
    prints both).

    Parameters
    ----------
    key : bytes, 16 bytes
    """

    def __init__(self, key: bytes) -> None:
        if len(key) != KEY_BYTES:
            raise SecOCError(f"Expected a {KEY_BYTES}-byte AES-128 key, but got {len(key)} "
                             "bytes.")
        # Imported here: a node with SecOC off does not pay for loading OpenSSL.
        from cryptography.hazmat.primitives import cmac
        from cryptography.hazmat.primitives.ciphers import algorithms

        self._keyed = cmac.CMAC(algorithms.AES(key))

    def mac(self, message: bytes) -> bytes:
        """The full 16-byte CMAC of ``message``."""
        context = self._keyed.copy()
        context.update(message)
        return context.finalize()


def cmac_aes128(key: bytes, message: bytes) -> bytes:
    """CMAC-AES-128 (RFC 4493, NIST SP 800-38B) of ``message`` under ``key``: 16 bytes."""
    return Authenticator(key).mac(message)


#: The session key derivation's label (module docstring).
SESSION_LABEL: Final = b"abs-can-bench SecOC session"


@functools.cache
def _kdf() -> Callable[[bytes, bytes], bytes]:
    """``(master key, context) -> session key``, its modules loaded once (a node with SecOC on
    loads them with its layer, not while a synchronisation waits for the first key)."""
    from cryptography.hazmat.primitives.ciphers import algorithms
    from cryptography.hazmat.primitives.kdf.kbkdf import KBKDFCMAC, CounterLocation, Mode

    def derive(master_key: bytes, context: bytes) -> bytes:
        kdf = KBKDFCMAC(algorithm=algorithms.AES, mode=Mode.CounterMode, length=KEY_BYTES,
                        rlen=4, llen=4, location=CounterLocation.BeforeFixed,
                        label=SESSION_LABEL, context=context, fixed=None)
        return kdf.derive(master_key)

    return derive


def session_key(master_key: bytes, ecu_nonce: bytes, plant_nonce: bytes) -> bytes:
    """The 16-byte session key of one synchronisation (module docstring).

    NIST SP 800-108 (rev. 1) KDF in counter mode, PRF CMAC-AES-128, a 32-bit counter before
    the fixed input ``label | 0x00 | context | L`` (L = 128 as 32 bits), context the ECU's nonce
    then the plant's, each big-endian in its DBC width.
    """
    if len(master_key) != KEY_BYTES:
        raise SecOCError(f"Expected a {KEY_BYTES}-byte AES-128 key, but got {len(master_key)} "
                         "bytes.")
    return _kdf()(master_key, ecu_nonce + plant_nonce)


# -- freshness ---------------------------------------------------------------------------------


def freshness_after(last: int, low_bits: int, tx_bits: int) -> int:
    """The smallest complete freshness above ``last`` whose low ``tx_bits`` are ``low_bits``.

    SecOC's reconstruction at a receiver that accepts only newer frames: with the received
    low bits above the last value's, the high bits stay; otherwise they advance by one. The
    result lies in ``last + 1 .. last + 2**tx_bits``.
    """
    modulo = 1 << tx_bits
    return last + 1 + ((low_bits - last - 1) % modulo)


def freshness_at_or_before(latest: int, low_bits: int, tx_bits: int) -> int:
    """The largest complete freshness at or below ``latest`` whose low bits are ``low_bits``.

    The reconstruction at a receiver that knows the newest value in use (the plant, for a
    command that answers one of its recent ticks). The result lies in
    ``latest - 2**tx_bits + 1 .. latest``.
    """
    return latest - ((latest - low_bits) % (1 << tx_bits))


# -- the secured messages, from the DBC --------------------------------------------------------


def _attribute(codec: Codec, message: str, name: str) -> str | int | float | None:
    found = codec.database.get_message_by_name(message)
    attributes = found.dbc.attributes if found.dbc is not None else {}
    attribute = attributes.get(name)
    return None if attribute is None else attribute.value


def _byte_field(codec: Codec, message: str, signal: str) -> SignalSpec:
    spec = codec.spec(message).signals.get(signal)
    if spec is None or spec.start_bit % 8 or spec.length % 8 or spec.is_signed:
        raise DatabaseError(
            f'Expected an unsigned, byte-aligned signal "{signal}" in message "{message}" '
            "(the SecOC layout rule)."
        )
    return spec


def _data_id(codec: Codec, message: str) -> int:
    value = _attribute(codec, message, "SecOCDataId")
    if not isinstance(value, int) or not 0 < value < 1 << DATA_ID_BITS:
        raise DatabaseError(f'Expected a SecOCDataId within 1..65535 for message "{message}", '
                            f"but got {value!r}.")
    return value


def _freshness_length(codec: Codec, message: str) -> int:
    value = _attribute(codec, message, "SecOCFreshnessValueLength")
    if not isinstance(value, int) or value <= 0 or value % 8:
        raise DatabaseError(f'Expected a SecOCFreshnessValueLength of whole bytes for message '
                            f'"{message}", but got {value!r}.')
    return value


@dataclass(frozen=True)
class SecuredPduSpec:
    """A secured message as the DBC defines it.

    Attributes
    ----------
    name, frame_id : str, int
        The secured message (``WheelSpeedSecured``, 0x108).
    authentic_name, authentic_id, authentic_length : str, int, int [bytes]
        The message it carries unchanged in its first bytes (``SecOCAuthenticPdu``).
    length : int [bytes]
        The secured frame's length: authentic PDU, truncated freshness, truncated MAC.
    data_id : int within [1, 65535]
        ``SecOCDataId``, first in the data to authenticate.
    freshness_bits : int [bit]
        Complete freshness length (``SecOCFreshnessValueLength``).
    freshness_tx_bits, mac_tx_bits : int [bit]
        What goes on the wire of each (the ``_Freshness`` and ``_MAC`` signals).
    """

    name: str
    frame_id: int
    authentic_name: str
    authentic_id: int
    authentic_length: int
    length: int
    data_id: int
    freshness_bits: int
    freshness_tx_bits: int
    mac_tx_bits: int


def secured_pdu_spec(codec: Codec, name: str) -> SecuredPduSpec:
    """The secured message ``name``, checked against the contract's SecOC rules.

    The rules: ``SecOCAuthenticPdu`` names a message whose signals the secured one repeats
    exactly in its first bytes (so ``cantools decode`` shows the values of a secured frame and
    the two cannot drift apart); the ``_Freshness`` and ``_MAC`` signals follow, byte-aligned
    and in that order, and end the frame.

    Raises
    ------
    DatabaseError
        The DBC breaks one of the rules (naming the message and what is wrong).
    """
    spec = codec.spec(name)
    authentic_name = _attribute(codec, name, "SecOCAuthenticPdu")
    if not isinstance(authentic_name, str) or not authentic_name:
        raise DatabaseError(f'Expected a SecOCAuthenticPdu attribute on message "{name}".')
    authentic = codec.spec(authentic_name)
    database = codec.database
    secured_signals = database.get_message_by_name(name)
    for signal_name, signal in authentic.signals.items():
        repeated = spec.signals.get(signal_name)
        same = repeated is not None and (
            repeated.start_bit, repeated.length, repeated.scale, repeated.offset,
            repeated.minimum, repeated.maximum, repeated.is_signed) == (
            signal.start_bit, signal.length, signal.scale, signal.offset, signal.minimum,
            signal.maximum, signal.is_signed)
        if same:
            choices = (secured_signals.get_signal_by_name(signal_name).choices,
                       database.get_message_by_name(authentic_name)
                       .get_signal_by_name(signal_name).choices)
            same = choices[0] == choices[1]
        if not same:
            raise DatabaseError(
                f'Expected message "{name}" to repeat signal "{signal_name}" of '
                f'"{authentic_name}" exactly (layout, scaling, range and value table).'
            )
    freshness = _byte_field(codec, name, name + FRESHNESS_SUFFIX)
    mac = _byte_field(codec, name, name + MAC_SUFFIX)
    expected_layout = (authentic.length * 8, freshness.start_bit + freshness.length,
                       spec.length * 8)
    if (freshness.start_bit, mac.start_bit, mac.start_bit + mac.length) != expected_layout:
        raise DatabaseError(
            f'Expected message "{name}" to be "{authentic_name}" followed by '
            f"{name}{FRESHNESS_SUFFIX} and {name}{MAC_SUFFIX}, ending the frame."
        )
    if len(spec.signals) != len(authentic.signals) + 2:
        raise DatabaseError(f'Expected message "{name}" to hold only "{authentic_name}"\'s '
                            "signals and its freshness and MAC.")
    complete = _freshness_length(codec, name)
    if not 0 < freshness.length <= complete:
        raise DatabaseError(f'Expected the truncated freshness of "{name}" to be at most its '
                            f"SecOCFreshnessValueLength ({complete} bits).")
    return SecuredPduSpec(
        name=name, frame_id=spec.frame_id, authentic_name=authentic_name,
        authentic_id=authentic.frame_id, authentic_length=authentic.length, length=spec.length,
        data_id=_data_id(codec, name), freshness_bits=complete,
        freshness_tx_bits=freshness.length, mac_tx_bits=mac.length,
    )


class SecuredPdu:
    """Secure and verify one secured message (see the module docstring for the layout).

    Parameters
    ----------
    spec : SecuredPduSpec
    authenticator : Authenticator
    """

    def __init__(self, spec: SecuredPduSpec, authenticator: Authenticator) -> None:
        self.spec = spec
        self._mac = authenticator.mac
        self._data_id = spec.data_id.to_bytes(DATA_ID_BITS // 8, "big")
        self._fv_bytes = spec.freshness_bits // 8
        self._fv_tx_bytes = spec.freshness_tx_bits // 8
        self._fv_tx_mask = (1 << spec.freshness_tx_bits) - 1
        self._mac_bytes = spec.mac_tx_bits // 8
        self._authentic_length = spec.authentic_length
        self._fv_limit = 1 << spec.freshness_bits

    def truncated_mac(self, authentic: bytes, freshness: int) -> bytes:
        """The MAC's first bytes for ``authentic`` at complete ``freshness``."""
        return self._mac(self._data_id + authentic
                         + freshness.to_bytes(self._fv_bytes, "big"))[:self._mac_bytes]

    def secure(self, authentic: bytes, freshness: int) -> bytes:
        """The secured payload of ``authentic`` (the authentic message's payload).

        Raises
        ------
        SecOCError
            ``freshness`` does not fit the complete freshness length (the counter ran out).
        """
        if not 0 <= freshness < self._fv_limit:
            raise SecOCError(f"Expected a freshness value within 0..{self._fv_limit - 1} for "
                             f"{self.spec.name}, but got {freshness}.")
        return (authentic
                + (freshness & self._fv_tx_mask).to_bytes(self._fv_tx_bytes, "little")
                + self.truncated_mac(authentic, freshness))

    def split(self, data: bytes) -> tuple[bytes, int, bytes] | None:
        """(authentic payload, freshness low bits, truncated MAC), or None for a wrong length."""
        if len(data) != self.spec.length:
            return None
        end = self._authentic_length
        fv_end = end + self._fv_tx_bytes
        return data[:end], int.from_bytes(data[end:fv_end], "little"), data[fv_end:]

    def verifies(self, authentic: bytes, freshness: int, mac: bytes) -> bool:
        """Whether ``mac`` is the truncated MAC of ``authentic`` at ``freshness``."""
        if not 0 <= freshness < self._fv_limit:
            return False
        return hmac.compare_digest(self.truncated_mac(authentic, freshness), mac)


def secured_message_names(codec: Codec) -> tuple[str, ...]:
    """The contract's secured messages, every vehicle's: each message with a
    ``SecOCAuthenticPdu`` attribute, in frame-ID order."""
    return tuple(message.name for message in sorted(codec.database.messages,
                                                    key=lambda m: m.frame_id)
                 if _attribute(codec, message.name, "SecOCAuthenticPdu"))


def authenticator_stripper(codec: Codec) -> Callable[[Frame], Frame]:
    """A function that turns a secured frame into the authentic frame it carries, unverified.

    For reading a recording (``abs-bench decode``, ``replay``): what the nodes verified during
    the run is decoded as the plain messages; a frame of another message, or of a secured one
    with a wrong length, comes back as it is.
    """
    specs = {spec.frame_id: spec for spec in (secured_pdu_spec(codec, name)
                                              for name in secured_message_names(codec))}

    def strip(frame: Frame) -> Frame:
        spec = specs.get(frame.arbitration_id)
        if spec is None or len(frame.data) != spec.length:
            return frame
        return Frame(spec.authentic_id, frame.data[:spec.authentic_length])

    return strip


# -- freshness synchronisation ---------------------------------------------------------------

#: The synchronisation messages and their fields (see :mod:`abs_dbc.secoc_nodes`).
SYNC_REQUEST = "SecOCSyncRequest"
SYNC_RESPONSE = "SecOCSyncResponse"
_NONCE_SIGNAL = "SyncNonce"
_SYNC_PLANT_NONCE_SIGNAL = "SyncPlantNonce"
_SYNC_MAC_SIGNAL = "SyncMAC"


class SyncProtocol:
    """The session's synchronisation frames: the ECU's nonce asked with, the plant's answered.

    The request carries the ECU's random nonce; the response the plant's, and the first bits of
    a CMAC under the session key the two nonces give (:func:`session_key`) over the response's
    data ID and both nonces (``SecOCSyncResponse``'s DBC comment gives the layout). It verifies
    only for the request it answers, and only where the master key is known.

    Parameters
    ----------
    codec : Codec
    """

    def __init__(self, codec: Codec) -> None:
        request = codec.spec(SYNC_REQUEST)
        response = codec.spec(SYNC_RESPONSE)
        nonce = _byte_field(codec, SYNC_REQUEST, _NONCE_SIGNAL)
        plant_nonce = _byte_field(codec, SYNC_RESPONSE, _SYNC_PLANT_NONCE_SIGNAL)
        mac = _byte_field(codec, SYNC_RESPONSE, _SYNC_MAC_SIGNAL)
        if ((nonce.start_bit, nonce.length) != (0, request.length * 8)
                or (plant_nonce.start_bit, mac.start_bit) != (0, plant_nonce.length)
                or mac.start_bit + mac.length != response.length * 8):
            raise DatabaseError(
                f'Expected "{SYNC_REQUEST}" to be its nonce and "{SYNC_RESPONSE}" the plant\'s '
                "nonce then its MAC, each filling the frame."
            )
        self.request_id = request.frame_id
        self.response_id = response.frame_id
        self.nonce_bits = nonce.length
        self.plant_nonce_bits = plant_nonce.length
        self._nonce_bytes = nonce.length // 8
        self._plant_nonce_bytes = plant_nonce.length // 8
        self._mac_bytes = mac.length // 8
        self._data_id = _data_id(codec, SYNC_RESPONSE).to_bytes(DATA_ID_BITS // 8, "big")
        _kdf()  # loaded now, not when the first response is waited for

    def request(self, nonce: int) -> Frame:
        """The request frame carrying the ECU's ``nonce``."""
        return Frame(self.request_id, nonce.to_bytes(self._nonce_bytes, "little"))

    def nonce_of(self, data: bytes) -> int | None:
        """The nonce a request carries, or None for a wrong length."""
        if len(data) != self._nonce_bytes:
            return None
        return int.from_bytes(data, "little")

    def session_key(self, master_key: bytes, nonce: int, plant_nonce: int) -> bytes:
        """The session key of the ECU's ``nonce`` and the plant's ``plant_nonce``."""
        return session_key(master_key, nonce.to_bytes(self._nonce_bytes, "big"),
                           plant_nonce.to_bytes(self._plant_nonce_bytes, "big"))

    def _truncated_mac(self, session: Authenticator, nonce: int, plant_nonce: int) -> bytes:
        return session.mac(self._data_id + nonce.to_bytes(self._nonce_bytes, "big")
                           + plant_nonce.to_bytes(self._plant_nonce_bytes, "big")
                           )[:self._mac_bytes]

    def response(self, session: Authenticator, nonce: int, plant_nonce: int) -> Frame:
        """The response to the ECU's ``nonce`` with the plant's, MAC'd under ``session`` (the
        session key of the two)."""
        return Frame(self.response_id, plant_nonce.to_bytes(self._plant_nonce_bytes, "little")
                     + self._truncated_mac(session, nonce, plant_nonce))

    def plant_nonce_of(self, data: bytes) -> int | None:
        """The plant's nonce a response carries (unverified), or None for a wrong length."""
        if len(data) != self._plant_nonce_bytes + self._mac_bytes:
            return None
        return int.from_bytes(data[:self._plant_nonce_bytes], "little")

    def verifies(self, data: bytes, session: Authenticator, nonce: int) -> bool:
        """Whether a response verifies for the ECU's ``nonce`` under ``session``."""
        plant_nonce = self.plant_nonce_of(data)
        if plant_nonce is None:
            return False
        return hmac.compare_digest(self._truncated_mac(session, nonce, plant_nonce),
                                   data[self._plant_nonce_bytes:])
