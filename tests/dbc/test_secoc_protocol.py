"""The SecOC protocol pieces: the CMAC, the session key, the secured layout the DBC describes,
freshness, and the key file.

The CMAC is checked two ways: against the published AES-CMAC test vectors of RFC 4493 (section
4), and against RFC 4493's algorithm written out here from AES itself (subkeys, padding, CBC), on
random keys and messages. The session key is checked against NIST SP 800-108's counter-mode KDF
written out here from that CMAC. The layout is checked against the DBC's own description,
computed here independently of :mod:`abs_dbc.secoc`'s code. The key file is refused where ssh
would refuse a private key, and read in bounded space whatever it is.
"""

from __future__ import annotations

import os
import re
import stat
import subprocess
import sys
import time
from pathlib import Path

import pytest
from cryptography.hazmat.primitives.ciphers import Cipher, algorithms, modes
from hypothesis import given, settings
from hypothesis import strategies as st

from abs_dbc import DBC_PATH, Frame, default_codec
from abs_dbc.codec import Codec
from abs_dbc.errors import DatabaseError, SecOCError
from abs_dbc.rawcan import pack_frame
from abs_dbc.secoc import (
    SESSION_LABEL,
    Authenticator,
    SecuredPdu,
    SyncProtocol,
    cmac_aes128,
    freshness_after,
    freshness_at_or_before,
    secured_pdu_spec,
    session_key,
)
from abs_dbc.secoc_keys import (
    MAX_KEY_FILE_BYTES,
    generate_key,
    key_path,
    load_key,
    weak_key_reason,
)

RFC4493_KEY = bytes.fromhex("2b7e151628aed2a6abf7158809cf4f3c")
RFC4493_MESSAGE = bytes.fromhex(
    "6bc1bee22e409f96e93d7e117393172a"
    "ae2d8a571e03ac9c9eb76fac45af8e51"
    "30c81c46a35ce411e5fbc1191a0a52ef"
    "f69f2445df4f9b17ad2b417be66c3710"
)
#: RFC 4493 section 4: (message length [bytes], CMAC).
RFC4493_EXAMPLES = [
    (0, "bb1d6929e95937287fa37d129b756746"),
    (16, "070a16b46b4d4144f79bdd9dd04a287c"),
    (40, "dfa66747de9ae63030ca32611497c827"),
    (64, "51f0bebf7e3b9d92fc49741779363cfe"),
]
#: RFC 4493 section 4, subkey generation: AES-128(K, 0), K1, K2.
RFC4493_SUBKEYS = ("7df76b0c1ab899b33e42f047b91b546f", "fbeed618357133667c85e08f7236a8de",
                   "f7ddac306ae266ccf90bc11ee46d513b")


# -- an independent CMAC, RFC 4493 section 2.3-2.4, from AES-128 itself ----------------------


def _aes(key: bytes, block: bytes) -> bytes:
    encryptor = Cipher(algorithms.AES(key), modes.ECB()).encryptor()
    return encryptor.update(block) + encryptor.finalize()


def _double(block: bytes) -> bytes:
    """Multiply by x in GF(2^128): shift left one bit, XOR R_128 = 0x87 if a bit fell off."""
    value = int.from_bytes(block, "big") << 1
    if value >> 128:
        value = (value & ((1 << 128) - 1)) ^ 0x87
    return value.to_bytes(16, "big")


def _subkeys(key: bytes) -> tuple[bytes, bytes, bytes]:
    l_block = _aes(key, bytes(16))
    k1 = _double(l_block)
    return l_block, k1, _double(k1)


def _xor(a: bytes, b: bytes) -> bytes:
    return bytes(x ^ y for x, y in zip(a, b, strict=True))


def reference_cmac(key: bytes, message: bytes) -> bytes:
    _l, k1, k2 = _subkeys(key)
    blocks = [message[i:i + 16] for i in range(0, len(message), 16)] or [b""]
    last = blocks[-1]
    if len(last) == 16:
        blocks[-1] = _xor(last, k1)
    else:
        blocks[-1] = _xor(last + b"\x80" + bytes(15 - len(last)), k2)
    state = bytes(16)
    for block in blocks:
        state = _aes(key, _xor(state, block))
    return state


def test_rfc4493_subkeys_of_the_independent_construction() -> None:
    assert tuple(b.hex() for b in _subkeys(RFC4493_KEY)) == RFC4493_SUBKEYS


@pytest.mark.parametrize(("length", "expected"), RFC4493_EXAMPLES)
def test_cmac_matches_the_rfc4493_test_vectors(length: int, expected: str) -> None:
    message = RFC4493_MESSAGE[:length]
    assert cmac_aes128(RFC4493_KEY, message).hex() == expected
    assert reference_cmac(RFC4493_KEY, message).hex() == expected
    # The copied keyed context of Authenticator gives the same, call after call.
    authenticator = Authenticator(RFC4493_KEY)
    assert [authenticator.mac(message).hex() for _ in range(3)] == [expected] * 3


@settings(max_examples=200, deadline=None)
@given(key=st.binary(min_size=16, max_size=16), message=st.binary(max_size=80))
def test_cmac_equals_rfc4493_built_from_aes(key: bytes, message: bytes) -> None:
    assert cmac_aes128(key, message) == reference_cmac(key, message)


def test_a_key_of_the_wrong_length_is_refused() -> None:
    with pytest.raises(SecOCError, match="16-byte AES-128 key"):
        Authenticator(bytes(15))


# -- the layout the DBC describes --------------------------------------------------------------

CODEC = default_codec()


@pytest.mark.parametrize(("name", "authentic", "length", "fd"), [
    ("BrakeTorqueCmdSecured", "BrakeTorqueCmd", 8, False),
    ("WheelSpeedSecured", "WheelSpeed", 12, True),
    ("BrakeTorqueCmd4WSecured", "BrakeTorqueCmd4W", 12, True),
    ("WheelSpeeds4WSecured", "WheelSpeeds4W", 12, True),
])
def test_secured_messages_are_profile1_layouts(name: str, authentic: str, length: int,
                                               fd: bool) -> None:
    spec = secured_pdu_spec(CODEC, name)
    assert (spec.authentic_name, spec.length, spec.freshness_tx_bits, spec.mac_tx_bits,
            spec.freshness_bits) == (authentic, length, 8, 24, 40)
    assert CODEC.database.get_message_by_name(name).is_fd is fd
    assert spec.length == CODEC.spec(authentic).length + 4


@settings(max_examples=100, deadline=None)
@given(key=st.binary(min_size=16, max_size=16), freshness=st.integers(0, (1 << 40) - 1),
       counter=st.integers(0, 15), torque_dnm=st.integers(0, 40000), active=st.integers(0, 1))
def test_a_secured_command_is_what_the_dbc_comment_says(
    key: bytes, freshness: int, counter: int, torque_dnm: int, active: int
) -> None:
    authentic = CODEC.message("BrakeTorqueCmd", scaling=False).pack(
        BrakeTorqueCmd_Counter=counter, AbsActive=active, TorqueRequest=torque_dnm)
    data_id = int(CODEC.database.get_message_by_name("BrakeTorqueCmdSecured")
                  .dbc.attributes["SecOCDataId"].value)
    pdu = SecuredPdu(secured_pdu_spec(CODEC, "BrakeTorqueCmdSecured"), Authenticator(key))
    secured = pdu.secure(authentic, freshness)
    # DataId (2 bytes) | authentic PDU | complete freshness (5 bytes), big-endian; 24 MAC bits.
    mac = reference_cmac(key, data_id.to_bytes(2, "big") + authentic
                         + freshness.to_bytes(5, "big"))
    assert secured == authentic + bytes([freshness & 0xFF]) + mac[:3]
    # The secured frame decodes, through the codec, to the very same signals.
    values = CODEC.message("BrakeTorqueCmdSecured", scaling=False).decode(secured)[2]
    assert (values.BrakeTorqueCmd_Counter, values.AbsActive, values.TorqueRequest) == (
        counter, active, torque_dnm)
    assert values.BrakeTorqueCmdSecured_Freshness == freshness & 0xFF
    assert pdu.split(secured) == (authentic, freshness & 0xFF, mac[:3])
    assert pdu.verifies(authentic, freshness, mac[:3])
    assert not pdu.verifies(authentic, freshness + 1, mac[:3])
    assert not pdu.verifies(authentic, freshness + 256, mac[:3])


@settings(max_examples=50, deadline=None)
@given(key=st.binary(min_size=16, max_size=16), freshness=st.integers(0, (1 << 40) - 1),
       counter=st.integers(0, 15), mask=st.integers(0, 15),
       torques_nm=st.lists(st.integers(0, 4000), min_size=4, max_size=4))
def test_a_secured_four_wheel_command_is_what_the_dbc_comment_says(
    key: bytes, freshness: int, counter: int, mask: int, torques_nm: list[int]
) -> None:
    corners = dict(zip(("TorqueFL", "TorqueFR", "TorqueRL", "TorqueRR"), torques_nm,
                       strict=True))
    authentic = CODEC.message("BrakeTorqueCmd4W", scaling=False).pack(
        BrakeTorqueCmd4W_Counter=counter, AbsActiveMask=mask, **corners)
    data_id = int(CODEC.database.get_message_by_name("BrakeTorqueCmd4WSecured")
                  .dbc.attributes["SecOCDataId"].value)
    pdu = SecuredPdu(secured_pdu_spec(CODEC, "BrakeTorqueCmd4WSecured"), Authenticator(key))
    secured = pdu.secure(authentic, freshness)
    # The quarter car's layout: data ID | the 8-byte PDU | freshness, the MAC's byte 9 on.
    mac = reference_cmac(key, data_id.to_bytes(2, "big") + authentic
                         + freshness.to_bytes(5, "big"))
    assert secured == authentic + bytes([freshness & 0xFF]) + mac[:3]
    values = CODEC.message("BrakeTorqueCmd4WSecured", scaling=False).decode(secured)[2]
    assert values.AbsActiveMask == mask
    assert [getattr(values, name) for name in corners] == torques_nm
    assert values.BrakeTorqueCmd4WSecured_MAC == int.from_bytes(mac[:3], "little")
    assert pdu.verifies(authentic, freshness, mac[:3])
    assert not pdu.verifies(authentic, freshness + 256, mac[:3])


# -- the session key ---------------------------------------------------------------------------


def _sp800_108_counter_cmac(key: bytes, label: bytes, context: bytes) -> bytes:
    """NIST SP 800-108 rev. 1, section 4.1, one 128-bit block: PRF(K, [1]_32 || Label || 0x00
    || Context || [L]_32), the PRF being the RFC 4493 construction of this file."""
    fixed = label + b"\x00" + context + (128).to_bytes(4, "big")
    return reference_cmac(key, (1).to_bytes(4, "big") + fixed)


@settings(max_examples=50, deadline=None)
@given(master=st.binary(min_size=16, max_size=16), ecu=st.binary(min_size=6, max_size=6),
       plant=st.binary(min_size=5, max_size=5))
def test_the_session_key_is_sp800_108_counter_mode_with_cmac(master: bytes, ecu: bytes,
                                                             plant: bytes) -> None:
    assert session_key(master, ecu, plant) == _sp800_108_counter_cmac(
        master, SESSION_LABEL, ecu + plant)


def test_every_nonce_and_the_master_key_change_the_session_key() -> None:
    ecu, plant = bytes(range(6)), bytes(range(10, 15))
    base = session_key(RFC4493_KEY, ecu, plant)
    assert base != RFC4493_KEY
    others = [session_key(RFC4493_KEY, bytes([1]) + ecu[1:], plant),
              session_key(RFC4493_KEY, ecu, plant[:-1] + bytes([0])),
              session_key(bytes(reversed(RFC4493_KEY)), ecu, plant)]
    assert len({base, *others}) == 4


def test_a_sync_response_verifies_only_for_its_nonce_and_its_session() -> None:
    sync = SyncProtocol(CODEC)
    nonce, plant_nonce = 0x123456789ABC, 0xA1B2C3D4E5
    session = Authenticator(sync.session_key(RFC4493_KEY, nonce, plant_nonce))
    response = sync.response(session, nonce, plant_nonce)
    assert response.arbitration_id == CODEC.frame_id("SecOCSyncResponse")
    # The DBC's comment: the plant's nonce (little-endian, as every signal), then the first 24
    # bits of CMAC(session key, data ID | ECU nonce | plant nonce), big-endian.
    data_id = int(CODEC.database.get_message_by_name("SecOCSyncResponse")
                  .dbc.attributes["SecOCDataId"].value)
    mac = reference_cmac(session_key(RFC4493_KEY, nonce.to_bytes(6, "big"),
                                    plant_nonce.to_bytes(5, "big")),
                        data_id.to_bytes(2, "big") + nonce.to_bytes(6, "big")
                        + plant_nonce.to_bytes(5, "big"))
    assert response.data == plant_nonce.to_bytes(5, "little") + mac[:3]
    values = CODEC.message("SecOCSyncResponse", scaling=False).decode(response.data)[2]
    assert values.SyncPlantNonce == plant_nonce
    assert sync.plant_nonce_of(response.data) == plant_nonce
    assert sync.verifies(response.data, session, nonce)
    assert not sync.verifies(response.data, session, nonce + 1)
    other = Authenticator(sync.session_key(bytes(16), nonce, plant_nonce))
    assert not sync.verifies(response.data, other, nonce)
    assert not sync.verifies(response.data[:-1], session, nonce)
    request = sync.request(nonce)
    assert sync.nonce_of(request.data) == nonce
    assert sync.nonce_of(request.data + b"\0") is None


def _edited_codec(tmp_path: Path, old: str, new: str) -> Codec:
    text = DBC_PATH.read_text(encoding="utf-8")
    assert old in text
    path = tmp_path / "edited.dbc"
    path.write_text(text.replace(old, new, 1), encoding="utf-8")
    return Codec(path)


def test_a_secured_message_that_drifts_from_its_authentic_one_is_refused(tmp_path: Path) -> None:
    codec = _edited_codec(tmp_path, ' SG_ TorqueRequest : 16|16@1+ (0.1,0) [0|4000] "Nm" PLANT\n'
                                    ' SG_ BrakeTorqueCmdSecured_Freshness',
                          ' SG_ TorqueRequest : 16|16@1+ (0.1,0) [0|3000] "Nm" PLANT\n'
                          ' SG_ BrakeTorqueCmdSecured_Freshness')
    with pytest.raises(DatabaseError, match='repeat signal "TorqueRequest"'):
        secured_pdu_spec(codec, "BrakeTorqueCmdSecured")


def test_an_fd_message_must_be_longer_than_a_classic_frame(tmp_path: Path) -> None:
    with pytest.raises(DatabaseError, match="CAN FD frame"):
        _edited_codec(tmp_path, 'BA_ "VFrameFormat" BO_ 264 14;',
                      'BA_ "VFrameFormat" BO_ 264 14;\nBA_ "VFrameFormat" BO_ 160 14;')


def test_fd_frames_go_on_the_wire_as_python_can_packs_them() -> None:
    from can.interfaces.socketcan.socketcan import build_can_frame

    for data in (bytes(range(12)), bytes(range(8)), b"\x01"):
        frame = Frame(0x108, data)
        assert frame.is_fd is (len(data) > 8)
        assert pack_frame(frame) == build_can_frame(frame.to_message())


def test_the_logger_writes_fd_frames_as_python_can_does_and_the_reader_reads_them(
    tmp_path: Path,
) -> None:
    from abs_bench.logs.buslog import FrameLogWriter
    from abs_bench.logs.candump import parse_line
    from abs_bench.runs.buslogger import _candump_line

    frame = Frame(0x108, bytes(range(12)))
    with FrameLogWriter(tmp_path / "fd.log", channel="vcan0") as writer:  # python-can's writer
        writer.write_frame(frame, 1.5)
    by_python_can = (tmp_path / "fd.log").read_text(encoding="ascii")
    line = _candump_line(1.5, "vcan0", 0x108, frame.data, True, fd_flags=0x04)
    assert line == by_python_can == "(1.500000) vcan0 108##0000102030405060708090A0B R\n"
    assert parse_line(line.rstrip("\n")) == (1.5, frame)


# -- freshness ---------------------------------------------------------------------------------


@given(last=st.integers(0, 1 << 40), low=st.integers(0, 255))
def test_freshness_after_is_the_next_value_with_those_low_bits(last: int, low: int) -> None:
    value = freshness_after(last, low, 8)
    assert last < value <= last + 256 and value & 0xFF == low
    assert value - 256 <= last  # the smallest such value above last


@given(latest=st.integers(256, 1 << 40), low=st.integers(0, 255))
def test_freshness_at_or_before_is_the_newest_value_with_those_low_bits(latest: int,
                                                                        low: int) -> None:
    value = freshness_at_or_before(latest, low, 8)
    assert latest - 256 < value <= latest and value & 0xFF == low


# -- the key file ------------------------------------------------------------------------------


def test_a_generated_key_is_private_loads_and_is_never_overwritten(tmp_path: Path) -> None:
    path = tmp_path / "conf" / "secoc.key"
    assert generate_key(path) is True
    key = load_key(path)
    assert len(key) == 16
    assert stat.S_IMODE(path.stat().st_mode) == 0o600
    assert generate_key(path) is False
    assert load_key(path) == key


def _private(path: Path, text: str) -> Path:
    path.write_text(text, encoding="ascii")
    path.chmod(0o600)
    return path


@pytest.mark.parametrize(("text", "match"), [
    (None, "there is none"),
    ("not hex at all\n", "32 hex digits"),
    ("00112233\n", "32 hex digits"),
    ("\xff" * 40 + "\n", "32 hex digits"),
])
def test_a_missing_or_bad_key_file_is_one_clear_error(tmp_path: Path, text: str | None,
                                                      match: str) -> None:
    path = tmp_path / "secoc.key"
    if text is not None:
        path.write_bytes(text.encode("latin-1"))
        path.chmod(0o600)
    with pytest.raises(SecOCError, match=match) as caught:
        load_key(path)
    assert "\n" not in str(caught.value)


@pytest.mark.parametrize(("key", "why"), [
    ("00" * 16, "the same byte"),
    ("ff" * 16, "the same byte"),
    ("deadbeef" * 4, "a pattern of 4 bytes"),
    ("0123456789abcdef" * 2, "a pattern of 8 bytes"),
    (bytes(range(16)).hex(), "bytes counting up or down"),
    (bytes(range(200, 184, -1)).hex(), "bytes counting up or down"),
])
def test_a_weak_key_is_refused(tmp_path: Path, key: str, why: str) -> None:
    path = _private(tmp_path / "secoc.key", f"# a placeholder\n{key}\n")
    with pytest.raises(SecOCError, match=f"weak \\({why}") as caught:
        load_key(path)
    assert "\n" not in str(caught.value)


@settings(max_examples=300, deadline=None)
@given(key=st.binary(min_size=16, max_size=16))
def test_weak_keys_are_those_of_the_rules_only(key: bytes) -> None:
    periodic = any(all(key[i] == key[i - p] for i in range(p, 16)) for p in range(1, 9))
    steps = {(key[i + 1] - key[i]) % 256 for i in range(15)}
    assert (weak_key_reason(key) is not None) == (periodic or len(steps) == 1)


@pytest.mark.parametrize("mode", [0o640, 0o604, 0o620, 0o602, 0o644, 0o666])
def test_a_key_others_can_read_or_write_is_refused_with_the_chmod_that_fixes_it(
    tmp_path: Path, mode: int
) -> None:
    path = tmp_path / "secoc.key"
    generate_key(path)
    path.chmod(mode)
    with pytest.raises(SecOCError,
                       match=re.escape(f"mode is {mode:04o}; `chmod 600 {path}` fixes that")):
        load_key(path)
    path.chmod(0o600)
    assert len(load_key(path)) == 16


def test_a_key_in_a_directory_others_can_write_is_refused_unless_it_is_sticky(
    tmp_path: Path
) -> None:
    shared = tmp_path / "shared"
    shared.mkdir()
    path = shared / "secoc.key"
    generate_key(path)
    shared.chmod(0o777)
    with pytest.raises(SecOCError, match=re.escape(f"`chmod o-w {shared}` fixes that")):
        load_key(path)
    # Below it too: whoever may rename the directory above can swap the key.
    deeper = shared / "deeper"
    deeper.mkdir(mode=0o700)
    generate_key(deeper / "secoc.key")
    with pytest.raises(SecOCError, match=re.escape(f"{shared} is writable by others")):
        load_key(deeper / "secoc.key")
    shared.chmod(0o1777)  # sticky, as /tmp: others cannot remove or rename what is ours
    assert len(load_key(path)) == 16
    shared.chmod(0o700)


def test_a_key_file_that_is_not_a_regular_file_is_refused_without_reading(
    tmp_path: Path
) -> None:
    for special in (Path("/dev/zero"), Path("/dev/null")):
        with pytest.raises(SecOCError, match="regular file"):
            load_key(special)
    fifo = tmp_path / "fifo.key"
    os.mkfifo(fifo, 0o600)
    with pytest.raises(SecOCError, match="regular file"):  # at once: no writer is waited for
        load_key(fifo)
    with pytest.raises(SecOCError, match="regular file"):
        load_key(tmp_path)


def test_a_large_key_file_is_refused_before_it_is_read(tmp_path: Path) -> None:
    path = tmp_path / "huge.key"
    with path.open("wb") as handle:  # 200 MB, sparse: nothing of it need be read
        handle.truncate(200 * 1024 * 1024)
    path.chmod(0o600)
    with pytest.raises(SecOCError, match=f"at most {MAX_KEY_FILE_BYTES} bytes"):
        load_key(path)
    key = bytes.fromhex("3c4fcf098815f7aba6d2ae2816157e2b")
    just = _private(tmp_path / "just.key", "#" * (MAX_KEY_FILE_BYTES - 34) + "\n"
                    + key.hex() + "\n")
    assert just.stat().st_size == MAX_KEY_FILE_BYTES
    assert load_key(just) == key
    with just.open("a", encoding="ascii") as handle:
        handle.write("\n")
    with pytest.raises(SecOCError, match=f"at most {MAX_KEY_FILE_BYTES} bytes"):
        load_key(just)


@pytest.mark.slow
@pytest.mark.parametrize("how", ["option", "environment"])
def test_a_key_from_dev_zero_is_one_line_at_once_on_every_reader(tmp_path: Path,
                                                                 how: str) -> None:
    """/dev/zero grew a reader to 23.7 GB before the out-of-memory killer ended it: now the
    nodes and the bench refuse it in one line, at once."""
    option = ["--secoc-key", "/dev/zero"] if how == "option" else []
    env = {**os.environ, "ABS_BENCH_SECOC_KEY": "/dev/zero"} if how == "environment" else None
    commands = [
        [sys.executable, "-m", "abs_ecu.node", "--secoc", "on", *option],
        [sys.executable, "-m", "abs_plant.node", "--secoc", "on", *option],
        [sys.executable, "-m", "abs_bench.cli", "run", "--bus", "inprocess", "--secoc", "on",
         *option, "--out", str(tmp_path / "out")],
    ]
    if how == "environment":  # a sweep's workers take the key the environment names
        commands.append([sys.executable, "-m", "abs_bench.cli", "sweep", "--secoc", "on",
                         "--end-time", "0.1", "--out", str(tmp_path / "sweeps"), "--quiet",
                         "--workers", "1"])
    for command in commands:
        start = time.monotonic()
        done = subprocess.run(command, capture_output=True, text=True, timeout=120, env=env)
        assert done.returncode != 0, command
        assert "Traceback" not in done.stderr and "regular file" in done.stdout + done.stderr
        assert time.monotonic() - start < 60
    assert not (tmp_path / "out").exists() and not (tmp_path / "sweeps").exists()


def test_the_key_path_comes_from_the_option_else_the_environment(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setenv("ABS_BENCH_SECOC_KEY", str(tmp_path / "env.key"))
    assert key_path(None) == tmp_path / "env.key"
    assert key_path(tmp_path / "opt.key") == tmp_path / "opt.key"
    monkeypatch.delenv("ABS_BENCH_SECOC_KEY")
    monkeypatch.setenv("XDG_CONFIG_HOME", str(tmp_path / "xdg"))
    assert key_path(None) == tmp_path / "xdg" / "abs-can-bench" / "secoc-dev.key"


@pytest.mark.slow
def test_the_setup_command_makes_the_key_once(tmp_path: Path) -> None:
    env = {**os.environ, "ABS_BENCH_SECOC_KEY": str(tmp_path / "k.key")}
    command = [sys.executable, "-m", "abs_dbc.secoc_keys", "generate"]
    first = subprocess.run(command, env=env, capture_output=True, text=True, check=True)
    second = subprocess.run(command, env=env, capture_output=True, text=True, check=True)
    assert "wrote a new" in first.stdout and "kept the" in second.stdout
    (tmp_path / "k.key").write_text("bad\n", encoding="ascii")  # (still 0600)
    bad = subprocess.run(command, env=env, capture_output=True, text=True)
    assert bad.returncode == 2 and "Traceback" not in bad.stderr
    assert len(bad.stderr.strip().splitlines()) == 1
