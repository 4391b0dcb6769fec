"""Processor-in-the-loop: the C firmware as a Cortex-M4 image under QEMU, fed a recorded stream.

:func:`build_image` cross-builds the same sources as the host library (``ecu/c/``) with Debian's
``arm-none-eabi-gcc -mcpu=cortex-m4 -mthumb -Os`` and picolibc (semihosting stdio), plus the
target harness (``ecu/c/harness/``), into ``fw.elf`` with a link map, ``-fstack-usage`` and
``-fcallgraph-info=su``. The replay harness is built once per vehicle (its
``ABS_HARNESS_VEHICLE``), so each image links one vehicle's firmware and its footprint is that
firmware's; the live image (:mod:`abs_bench.firmware.pil_node`) links both.
:func:`run_image` writes an input stream (the ECU's received frames of a recording plus
watchdog and hello events, :func:`encode_events`), runs ``qemu-system-arm -machine mps2-an386
-nographic -semihosting-config enable=on,target=native -icount shift=10 -kernel fw.elf`` in a
scratch directory and reads back the frames the target sent after each event.
:func:`replay_frames` is the bench's entry point: the plant frames of a recording in, the
target's frames out.

A firmware tree of the porting interface (``docs/porting.md``) gets its own replay image,
:func:`build_port_image`: the tree's sources and cantools' generated code with the port harness
(``ecu/c/harness/abs_port_harness.c``, its stream :func:`encode_port_events`) instead of our
firmware and ``abs_harness.c``; :func:`replay_port_frames` runs it, and the footprint functions
below walk its stack from the interface's entry points (:attr:`Image.entry_points`) and resolve
its function pointers from its own sources (:attr:`Image.interface_sources`).

Instructions per control tick, and why this method is sound: QEMU has no cycle counter for
M-profile cores, but in ``-icount`` mode it advances virtual time by exactly 2^shift ns per
executed instruction and makes device reads precise to the instruction. SysTick counts the
board's 25 MHz SYSCLK in that virtual time, so a SysTick difference of d counts across one
``abs_app_on_frame`` call is d · 40 ns / 2^shift ns instructions. ``shift=0`` (1 ns) would
resolve only 40 instructions; ``shift=10`` (1024 ns per instruction, 25.6 counts) resolves one
(:func:`counts_to_instructions` rounds). The interval includes the call itself and the two
counter reads. These are *instructions*, not cycles: on a real Cortex-M4 loads, taken branches
and divisions take more than one cycle, so the budget comparison states it.

Footprint, all read off the real build: flash = the firmware objects' ``.text``/``.rodata``
in the link map (code, fuzzy table, calibration, CRC table, cantools' pack/unpack; not the
harness or picolibc), RAM = ``sizeof`` the state (``abs_core_state_t``) and the whole instance
(``abs_app_t``, with the derived configuration) as the image reports them, stack = the deepest
call path from the app's entry points through the per-function stack usage GCC wrote (static),
and the bytes actually written below the harness' frame during the run (painting).
"""

from __future__ import annotations

import hashlib
import re
import shutil
import struct
import subprocess
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path

from abs_bench.errors import BenchError
from abs_bench.scratch import scratch_directory
from abs_dbc import Frame, default_codec
from abs_dbc.vehicles import DEFAULT_VEHICLE, vehicle
from abs_ecu import c_build, c_native, c_port
from abs_ecu.c_build import CBuildError
from abs_ecu.c_core import CCoreError, c_controller

CROSS_CC = "arm-none-eabi-gcc"
QEMU = "qemu-system-arm"
MACHINE = "mps2-an386"
ICOUNT_SHIFT = 10
SYSCLK_NS = 40  # mps2-an386 SYSCLK 25 MHz
TARGET_FLAGS = ("-mcpu=cortex-m4", "-mthumb", "-Os", "-ffunction-sections", "-fdata-sections",
                "-fstack-usage", "-fcallgraph-info=su")
LINK_FLAGS = ("--specs=picolibc.specs", "--oslib=semihost", "-Wl,--gc-sections",
              "-Wl,--defsym=__flash=0x0", "-Wl,--defsym=__flash_size=0x400000",
              "-Wl,--defsym=__ram=0x20000000", "-Wl,--defsym=__ram_size=0x400000",
              "-Wl,--defsym=__stack_size=0x4000")
#: Entry points of the firmware the harness calls (the worst stack is the deepest of them).
ENTRY_POINTS = ("abs_app_on_frame", "abs_app_on_watchdog", "abs_app_hello", "abs_app_init")
#: The cycle budget of one 1 ms control tick on a 168 MHz Cortex-M4.
TICK_BUDGET_CYCLES = 168_000
QEMU_TIMEOUT_S = 600.0

WATCHDOG = "watchdog"
HELLO = "hello"
Event = Frame | str


@dataclass(frozen=True)
class Image:
    """A built Cortex-M4 image."""

    directory: Path
    elf: Path
    map_file: Path
    firmware_objects: tuple[Path, ...]
    #: The firmware's functions the harness calls (the stack walk and the helpers start there).
    entry_points: tuple[str, ...] = ENTRY_POINTS
    #: The sources whose API objects assign the function pointers the firmware calls through
    #: (:func:`indirect_targets`); empty: our firmware's (``c_build.FIRMWARE_SOURCES``).
    interface_sources: tuple[Path, ...] = ()


def _need(tool: str) -> str:
    path = shutil.which(tool)
    if path is None:
        raise BenchError(f"Expected {tool} on PATH for the PIL build (scripts/setup installs "
                         "gcc-arm-none-eabi, picolibc-arm-none-eabi and qemu-system-arm), but "
                         "found none.")
    return path


def pil_unavailable_reason() -> str | None:
    """Why the PIL cannot run here (a tool is missing), or None."""
    for tool in (CROSS_CC, QEMU):
        if shutil.which(tool) is None:
            return f"{tool} is not installed (scripts/setup installs it as root)"
    return None


#: The images: the replay harness (semihosting files) and the live ECU (SysTick, UART0).
REPLAY = "replay"
LIVE = "live"
_IMAGE_SOURCES = {REPLAY: ("abs_harness.c", "abs_platform_m4.c"),
                  LIVE: ("abs_live.c", "abs_board_m4.c")}
#: The live image reads its command line through picolibc's semihosting start-up code.
_IMAGE_LINK = {REPLAY: (), LIVE: ("--crt0=semihost",)}
#: How the harnesses name a vehicle: the replay stream's header and build
#: (``ABS_HARNESS_VEHICLE``), the live image's command line.
VEHICLE_IDS = {"quarter-car": 0, "four-wheel": 1}
#: The slip target and rear axle as the harnesses take them (-1: the vehicle's, calibration's).
SLIP_TARGET_IDS = {None: -1, "fixed": 0, "adaptive": 1}
REAR_AXLE_IDS = {None: -1, "individual": 0, "select-low": 1}


def _vehicle_id(name: str) -> int:
    if name not in VEHICLE_IDS:
        raise BenchError(f"Expected a vehicle among {', '.join(VEHICLE_IDS)} for the PIL, but "
                         f"got {name!r}.")
    return VEHICLE_IDS[name]


def build_image(kind: str = REPLAY, vehicle_name: str = DEFAULT_VEHICLE) -> Image:
    """Cross-build (or reuse) the firmware with the ``kind`` harness into an image (module
    docstring): the replay image of ``vehicle_name``, or the live image (both vehicles; the
    name is not used). Both take the four-wheel car's calibration blocks from
    :func:`abs_ecu.c_native.native_calibration_c`, as the native ECU does."""
    cc = _need(CROSS_CC)
    if kind not in _IMAGE_SOURCES:
        raise BenchError(f"Expected a PIL image among {', '.join(_IMAGE_SOURCES)}, but got "
                         f"{kind!r}.")
    flags = [*c_build.WARNINGS, "-Werror", *TARGET_FLAGS, "-DABS_HARNESS_STACK_PAINT"]
    if kind == LIVE:
        directory = c_build.build_root() / f"pil-m4-{kind}"
    else:
        vehicle_id = _vehicle_id(vehicle_name)
        flags.append(f"-DABS_HARNESS_VEHICLE={vehicle_id}")
        directory = c_build.build_root() / ("pil-m4" if vehicle_id == 0
                                            else f"pil-m4-{vehicle_name}")
    elf = directory / "fw.elf"
    map_file = directory / "fw.map"
    calibration = c_native.native_calibration_c()
    stamp = c_build.inputs_digest([cc, c_build.compiler_version(cc), *flags, *LINK_FLAGS,
                                   *_IMAGE_LINK[kind], kind, calibration])
    src = c_build.source_dir()
    harness = src / "harness"
    firmware = [src / s for s in c_build.FIRMWARE_SOURCES]
    with c_build.build_lock(directory):
        if not c_build.is_fresh(directory, elf, stamp):
            gen = c_build.prepare_build_dir(directory)
            (gen / c_native.CALIBRATION_C).write_text(calibration, encoding="utf-8")
            firmware_all = [*firmware, gen / "abs_dbc.c", gen / c_native.CALIBRATION_C]
            objects = []
            for source in [*firmware_all, *(harness / name for name in _IMAGE_SOURCES[kind])]:
                obj = directory / (source.stem + ".o")
                strict = flags if source.parent != gen else [f for f in flags
                                                             if f != "-Wconversion"]
                c_build.run_tool([cc, *strict, "--specs=picolibc.specs", f"-I{src}", f"-I{gen}",
                                  f"-I{harness}", f"-I{src / 'native'}", "-c", str(source), "-o",
                                  str(obj)], f"cross-compiling {source.name}")
                objects.append(str(obj))
            c_build.run_tool([cc, *TARGET_FLAGS[:2], *LINK_FLAGS, *_IMAGE_LINK[kind],
                              f"-Wl,-Map={map_file}", "-o", str(elf), *objects],
                             f"linking the Cortex-M4 {kind} image")
            (directory / "stamp").write_text(stamp)
    names = [*(s.stem for s in firmware), "abs_dbc", Path(c_native.CALIBRATION_C).stem]
    return Image(directory, elf, map_file, tuple(directory / f"{name}.o" for name in names))


#: The port image's harness (``ecu/c/harness/abs_port_harness.c``) and its platform.
PORT_HARNESS_SOURCES = ("abs_port_harness.c", "abs_platform_m4.c")


def build_port_image(tree: Path) -> Image:
    """Cross-build (or reuse) a firmware tree of the porting interface (``docs/porting.md``)
    with the port harness into a replay image: the tree's ``.c`` files with the tree's flags
    (:data:`abs_ecu.c_port.TREE_FLAGS`, ``-Os`` for the target) and cantools' generated code,
    the harness with ours. Its firmware objects are the tree's and ``abs_dbc``; its entry
    points the interface's four.

    Raises
    ------
    BenchError
        No such directory, no sources, a source named as the harness' or the generated code's,
        gcc's first error line, the linker's first undefined or duplicate symbol.
    """
    cc = _need(CROSS_CC)
    tree = tree.resolve()
    try:
        sources = c_port.tree_sources(tree)
    except CBuildError as err:
        raise BenchError(str(err)) from err
    taken = {Path(name).stem for name in PORT_HARNESS_SOURCES} | {"abs_dbc"}
    clash = sorted(s.name for s in sources if s.stem in taken)
    if clash:
        raise BenchError(f"Expected the firmware tree {tree} to name no source as the PIL "
                         f"harness or the generated code does, but it has {', '.join(clash)}.")
    tree_flags = [f for f in c_port.TREE_FLAGS if not f.startswith("-O")]
    harness_flags = [*c_build.WARNINGS, "-Werror", "-DABS_HARNESS_STACK_PAINT"]
    header = c_build.source_dir() / c_port.PORT_HEADER
    stamp = c_build.inputs_digest([cc, c_build.compiler_version(cc), *tree_flags,
                                   *harness_flags, *TARGET_FLAGS, *LINK_FLAGS, str(tree),
                                   c_port.tree_sha256(tree), header.read_text("utf-8")])
    directory = (c_build.build_root() / "pil-m4-port"
                 / hashlib.sha256(str(tree).encode()).hexdigest()[:16])
    elf = directory / "fw.elf"
    map_file = directory / "fw.map"
    src = c_build.source_dir()
    harness = src / "harness"
    gen = directory / "gen"
    with c_build.build_lock(directory):
        if not c_build.is_fresh(directory, elf, stamp):
            try:
                c_build.prepare_build_dir(directory)
            except CBuildError as err:
                raise BenchError(str(err)) from err
            include = [f"-I{tree}", f"-I{c_port.port_dir()}", f"-I{gen}", f"-I{harness}"]
            objects = []
            for source in [*sources, gen / "abs_dbc.c",
                           *(harness / n for n in PORT_HARNESS_SOURCES)]:
                obj = directory / (source.stem + ".o")
                flags = harness_flags if source.parent == harness else tree_flags
                what = (f"the firmware tree's {source.name} ({tree}) for the Cortex-M4"
                        if source.parent == tree else f"{source.name} for the Cortex-M4")
                try:
                    c_port.compile_source([cc, *flags, *TARGET_FLAGS, "--specs=picolibc.specs",
                                           *include, "-c", str(source), "-o", str(obj)], what)
                except CBuildError as err:
                    raise BenchError(str(err)) from err
                objects.append(str(obj))
            done = subprocess.run([cc, *TARGET_FLAGS[:2], *LINK_FLAGS, f"-Wl,-Map={map_file}",
                                   "-o", str(elf), *objects],
                                  capture_output=True, text=True, check=False)
            if done.returncode != 0:
                line = c_port.first_line(done.stderr or done.stdout,
                                         ("undefined reference", "multiple definition", "error"))
                raise BenchError(f"Expected the firmware tree {tree} to link into the Cortex-M4 "
                                 f"image with the porting interface's entry points "
                                 f"({', '.join(c_port.ENTRY_POINTS)}), but the linker says: {line}")
            (directory / "stamp").write_text(stamp)
    return Image(directory, elf, map_file,
                 tuple(directory / f"{s.stem}.o" for s in [*sources, gen / "abs_dbc.c"]),
                 entry_points=c_port.ENTRY_POINTS,
                 interface_sources=(*sources, gen / "abs_dbc.c"))


# -- streams ------------------------------------------------------------------------------------


def encode_events(events: Iterable[Event], controller: str, tick_us: int,
                  z0_fixed_q15: int | None = None, *, vehicle_name: str = DEFAULT_VEHICLE,
                  slip_target: str | None = None, rear_axle: str | None = None) -> bytes:
    """The harness' input stream (format in ``ecu/c/harness/abs_harness.c``)."""
    try:
        controller_id = c_controller(controller).id
    except CCoreError as err:
        raise BenchError(str(err)) from err
    if slip_target not in SLIP_TARGET_IDS or rear_axle not in REAR_AXLE_IDS:
        raise BenchError(f"Expected a slip target among fixed, adaptive and a rear axle among "
                         f"individual, select-low, but got {slip_target!r}, {rear_axle!r}.")
    z0 = -1 if z0_fixed_q15 is None else z0_fixed_q15
    out = bytearray(b"ABSI" + struct.pack("<BBBhHbb", 2, _vehicle_id(vehicle_name),
                                          controller_id, z0, tick_us,
                                          SLIP_TARGET_IDS[slip_target],
                                          REAR_AXLE_IDS[rear_axle]))
    for event in events:
        if event == WATCHDOG:
            out.append(1)
        elif event == HELLO:
            out.append(2)
        elif isinstance(event, Frame):
            if len(event.data) > 8 or not 0 <= event.arbitration_id < 0x800:
                raise BenchError(f"Expected classic CAN frames with standard IDs for the PIL "
                                 f"harness, but got {event!r}.")
            out += struct.pack("<BHB", 0, event.arbitration_id, len(event.data)) + event.data
        else:
            raise BenchError(f"Expected a Frame, {WATCHDOG!r} or {HELLO!r}, but got {event!r}.")
    return bytes(out)


@dataclass(frozen=True)
class HarnessOutput:
    """What the harness wrote: frames and SysTick counts per event, and its trailer."""

    frames: list[list[Frame]]
    counts: list[int]
    stack_bytes: int
    state_bytes: int
    app_bytes: int


def decode_output(data: bytes) -> HarnessOutput:
    """Parse the harness' output stream; BenchError if it is cut short."""
    frames: list[list[Frame]] = []
    counts: list[int] = []
    i = 0
    try:
        while data[i] != 0xFF:
            count = data[i]
            (ticks,) = struct.unpack_from("<I", data, i + 1)
            i += 5
            replies = []
            for _ in range(count):
                frame_id, length = struct.unpack_from("<HB", data, i)
                replies.append(Frame(frame_id, bytes(data[i + 3:i + 3 + length])))
                i += 3 + length
            frames.append(replies)
            counts.append(ticks)
        events, stack, state, app = struct.unpack_from("<IIII", data, i + 1)
    except (IndexError, struct.error) as err:
        raise BenchError(f"Expected a complete harness output, but it ends at byte {i}.") from err
    if events != len(frames):
        raise BenchError(f"Expected {events} events in the harness output, but got "
                         f"{len(frames)}.")
    return HarnessOutput(frames, counts, stack, state, app)


def run_host_harness(executable: Path, stream: bytes) -> tuple[int, bytes, str]:
    """Run a native harness build over ``stream``: (exit status, output, stderr)."""
    with scratch_directory("abs-harness-") as tmp:
        in_path, out_path = Path(tmp) / "in.bin", Path(tmp) / "out.bin"
        in_path.write_bytes(stream)
        done = subprocess.run([str(executable), str(in_path), str(out_path)],
                              capture_output=True, text=True, check=False, timeout=600)
        output = out_path.read_bytes() if out_path.exists() else b""
        return done.returncode, output, done.stderr


def run_image(image: Image, stream: bytes,
              reasons: dict[int, str] | None = None) -> HarnessOutput:
    """Run the image under QEMU over ``stream`` (module docstring); a non-zero exit status is a
    BenchError, with its meaning from ``reasons`` where that has one."""
    qemu = _need(QEMU)
    with scratch_directory("abs-pil-") as tmp:
        work = Path(tmp)
        (work / "abs_in.bin").write_bytes(stream)
        try:
            done = subprocess.run(
                [qemu, "-machine", MACHINE, "-nographic", "-monitor", "none",
                 "-semihosting-config", "enable=on,target=native",
                 "-icount", f"shift={ICOUNT_SHIFT}", "-kernel", str(image.elf)],
                cwd=work, capture_output=True, text=True, check=False, timeout=QEMU_TIMEOUT_S,
                stdin=subprocess.DEVNULL)
        except subprocess.TimeoutExpired as err:
            raise BenchError(f"Expected the PIL run to end within {QEMU_TIMEOUT_S:g} s, but "
                             "QEMU was still running.") from err
        if done.returncode in (reasons or {}):
            raise BenchError(f"Expected the Cortex-M4 harness to exit 0, but it exited "
                             f"{done.returncode}: {(reasons or {})[done.returncode]}")
        if done.returncode != 0:
            raise BenchError(f"Expected the Cortex-M4 harness to exit 0, but it exited "
                             f"{done.returncode}: {(done.stderr or done.stdout).strip()[-300:]}")
        return decode_output((work / "abs_out.bin").read_bytes())


def counts_to_instructions(counts: int) -> int:
    """SysTick counts of one call → instructions (module docstring)."""
    return round(counts * SYSCLK_NS / (1 << ICOUNT_SHIFT))


def ecu_input_events(plant_frames: Iterable[Frame],
                     vehicle_name: str = DEFAULT_VEHICLE) -> list[Frame]:
    """The frames of a recording the vehicle's ECU listens to (its wire map's
    ``sent_to_ecu``: wheel speeds, pedal, inertial)."""
    codec = default_codec()
    wanted = {codec.frame_id(name) for name in vehicle(vehicle_name).wire.sent_to_ecu}
    return [f for f in plant_frames if f.arbitration_id in wanted]


def replay_frames(plant_frames: Iterable[Frame], controller: str, tick_us: int,
                  z0_fixed_q15: int | None = None, *, vehicle_name: str = DEFAULT_VEHICLE,
                  slip_target: str | None = None, rear_axle: str | None = None
                  ) -> tuple[list[Frame], HarnessOutput]:
    """Every frame the vehicle's replay image sends for a recording's plant frames, in order,
    and the run."""
    stream = encode_events(ecu_input_events(plant_frames, vehicle_name), controller, tick_us,
                           z0_fixed_q15, vehicle_name=vehicle_name, slip_target=slip_target,
                           rear_axle=rear_axle)
    result = run_image(build_image(REPLAY, vehicle_name), stream)
    return [f for replies in result.frames for f in replies], result


def encode_port_events(events: Iterable[Event], vehicle_name: str, tick_us: int) -> bytes:
    """The port harness' input stream (format in ``ecu/c/harness/abs_port_harness.c``)."""
    name = vehicle_name.encode()
    if not 0 < len(name) <= 31 or not 0 < tick_us <= 0xFFFFFFFF:
        raise BenchError(f"Expected a vehicle name of 1 to 31 bytes and a tick within "
                         f"[1, 4294967295] µs, but got {vehicle_name!r}, {tick_us}.")
    # The events' encoding is the replay harness' (its header cut off).
    header = len(encode_events([], "flc-vzlc", 1000))
    body = encode_events(events, "flc-vzlc", 1000)[header:]
    return b"ABSP" + struct.pack("<BIB", 1, tick_us, len(name)) + name + body


def replay_port_frames(plant_frames: Iterable[Frame], tree: Path, tick_us: int,
                       vehicle_name: str = DEFAULT_VEHICLE) -> tuple[list[Frame], HarnessOutput]:
    """Every frame a firmware tree's replay image (:func:`build_port_image`) sends for a
    recording's plant frames, in order, and the run; BenchError if its ``abs_port_init``
    refuses (exit 3) or a reply breaks the interface's bounds (exit 4)."""
    stream = encode_port_events(ecu_input_events(plant_frames, vehicle_name), vehicle_name,
                                tick_us)
    result = run_image(build_port_image(tree), stream, {
        3: f"the firmware tree's abs_port_init refused the {vehicle_name} at a {tick_us} µs "
           "tick",
        4: "the firmware tree replied beyond the porting interface's bounds (more than "
           "ABS_PORT_MAX_OUT frames, a frame longer than 8 bytes or an extended identifier)"})
    return [f for replies in result.frames for f in replies], result


# -- footprint ----------------------------------------------------------------------------------

def _map_line(kinds: tuple[str, ...]) -> re.Pattern[str]:
    names = "|".join(kind.lstrip(".") for kind in kinds)
    return re.compile(rf"^\s*(\.(?:{names})\S*)?\s+0x([0-9a-f]+)\s+0x([0-9a-f]+)\s+(\S+\.o)$")


FLASH_SECTIONS = (".text", ".rodata")
RAM_SECTIONS = (".data", ".bss")


def flash_bytes(image: Image) -> dict[str, int]:
    """Bytes of ``.text``/``.rodata`` per firmware object in the linked image (link map)."""
    return section_bytes(image, FLASH_SECTIONS)


def ram_bytes(image: Image) -> dict[str, int]:
    """Bytes of ``.data``/``.bss`` (static storage) per firmware object in the linked image."""
    return section_bytes(image, RAM_SECTIONS)


def section_bytes(image: Image, kinds: tuple[str, ...]) -> dict[str, int]:
    """Bytes of the ``kinds`` sections per firmware object in the linked image (link map)."""
    pattern = _map_line(kinds)
    wanted = {p.name: p.stem for p in image.firmware_objects}
    sizes: dict[str, int] = dict.fromkeys(wanted.values(), 0)
    section: str | None = None
    lines = image.map_file.read_text(encoding="utf-8", errors="replace").splitlines()
    # The map lists the sections --gc-sections dropped first ("Discarded input sections"): only
    # what follows "Linker script and memory map" is in the image.
    start = next((i for i, line in enumerate(lines)
                  if line.startswith("Linker script and memory map")), None)
    if start is None:
        raise BenchError(f"{image.map_file}: the link map has no memory map")
    for line in lines[start + 1:]:
        stripped = line.strip()
        if stripped.startswith(kinds) and " " not in stripped:
            section = stripped  # the name alone on its line; address, size, object follow
            continue
        match = pattern.match(line)
        if match is None:
            section = None if stripped.startswith(".") else section
            continue
        name = match.group(1) or section
        obj = Path(match.group(4)).name
        if name is not None and name.startswith(kinds) and obj in wanted:
            sizes[wanted[obj]] += int(match.group(3), 16)
        section = None
    return sizes


_CI_NODE = re.compile(r'node: \{ title: "([^"]+)" label: "[^"]*\\n[^"]*\\n(\d+) bytes')
_CI_EDGE = re.compile(r'edge: \{ sourcename: "([^"]+)" targetname: "([^"]+)" label: "([^"]+)"')


#: GCC's target of a call through a function pointer.
_INDIRECT_CALL = "__indirect_call"
#: A designated initializer of an interface's API object: ``.member = function``.
_INITIALIZER = re.compile(r"\.(\w+)\s*=\s*(\w+)\s*[,}]")
#: The callee a call site names: the member (or parameter) right before its argument list.
_CALLEE = re.compile(r"(\w+)\s*\(")


def indirect_targets(sources: Iterable[Path]) -> dict[str, set[tuple[str, str]]]:
    """Each function-pointer member of the firmware's interfaces and the functions its API
    objects assign to it (every ``.member = function`` of the sources), as (source, function).

    Each interface names its members apart (the controllers' ``step``, the entry policies'
    ``entry_step``, the observers' ``observer_observe``, the vehicles' ``core_parts``…), so the
    member a call site names says which interface it calls through."""
    targets: dict[str, set[tuple[str, str]]] = {}
    for source in sources:
        for member, function in _INITIALIZER.findall(source.read_text(encoding="utf-8")):
            targets.setdefault(member, set()).add((source.name, function))
    return targets


_FUNCTION = re.compile(r"^[0-9a-f]+ <([^>]+)>:$")
_INSN = re.compile(r"^\s+[0-9a-f]+:\s+(\S+)\s*(.*)$")
_REGISTERS = re.compile(r"\{([^}]*)\}")
_IMMEDIATE = re.compile(r"#(\d+)")
_TARGET = re.compile(r"<([^>+]+)>$")


def _register_count(operands: str) -> int:
    match = _REGISTERS.search(operands)
    if match is None:
        return 0
    count = 0
    for part in match.group(1).split(","):
        ends = part.strip().split("-")
        if len(ends) == 2:  # a range: r4-r7, d8-d15
            count += int(ends[1].strip()[1:]) - int(ends[0].strip()[1:]) + 1
        elif ends[0].strip():
            count += 1
    return count


def _frame_bytes(mnemonic: str, operands: str) -> int:
    """The bytes one instruction takes off the stack pointer (0 for any other)."""
    base = mnemonic.split(".")[0]
    if base == "push" or (base == "stmdb" and operands.startswith("sp!")):
        return 4 * _register_count(operands)
    if base == "vpush":
        width = 8 if "d" in operands else 4
        return width * _register_count(operands)
    if base in ("sub", "subw") and operands.startswith("sp,"):
        immediate = _IMMEDIATE.search(operands)
        return int(immediate.group(1)) if immediate else 0
    if base.startswith("str") and "[sp, #-" in operands and operands.endswith("]!"):
        return int(operands.rsplit("#-", 1)[1].rstrip("]!"))
    return 0


def disassembled_calls(image: Image) -> tuple[dict[str, int], dict[str, set[str]]]:
    """Every function of the linked image: the stack its own code takes (push, stmdb, vpush,
    sub sp, pre-indexed stores to sp, summed) and the functions it calls (``bl`` and branches
    to another function: tail calls), read off ``arm-none-eabi-objdump -d``.

    This is how the runtime helpers GCC calls without saying so in its call graph (libgcc's
    ``__aeabi_ldivmod`` and ``__udivmoddi4`` for a 64-bit division, picolibc's ``memcpy``)
    get their frames and their callers."""
    listing = subprocess.run([_need("arm-none-eabi-objdump"), "-d", "--no-show-raw-insn",
                              str(image.elf)], capture_output=True, text=True,
                             check=True).stdout
    frames: dict[str, int] = {}
    calls: dict[str, set[str]] = {}
    current: str | None = None
    for line in listing.splitlines():
        function = _FUNCTION.match(line)
        if function is not None:
            current = function.group(1)
            frames.setdefault(current, 0)
            calls.setdefault(current, set())
            continue
        insn = _INSN.match(line)
        if insn is None or current is None:
            continue
        mnemonic, operands = insn.group(1), insn.group(2)
        frames[current] += _frame_bytes(mnemonic, operands)
        if mnemonic.split(".")[0] in ("bl", "b"):
            target = _TARGET.search(operands)
            if target is not None and target.group(1) != current:
                calls[current].add(target.group(1))
    return frames, calls


def runtime_helpers(image: Image) -> dict[str, int]:
    """The library functions (libgcc, picolibc) the firmware's entry points reach, directly or
    through each other, and their bytes in the image (``nm -S``)."""
    sizes: dict[str, int] = {}
    starts: list[int] = []
    symbols: list[tuple[int, int, str]] = []
    for line in subprocess.run([_need("arm-none-eabi-nm"), "-S", "-n", str(image.elf)],
                               capture_output=True, text=True, check=True).stdout.splitlines():
        parts = line.split()
        if len(parts) == 4 and parts[2] in "tTwW":
            symbols.append((int(parts[0], 16), int(parts[1], 16), parts[3]))
        if len(parts) >= 3 and parts[-2] in "tTwW":
            starts.append(int(parts[0], 16))
    starts.sort()
    for address, size, name in symbols:
        if size == 0:  # an assembly routine without .size: up to the next function
            later = [a for a in starts if a > address]
            size = later[0] - address if later else 0
        sizes[name] = max(sizes.get(name, 0), size)
    for line in subprocess.run([_need("arm-none-eabi-nm"), "-n", str(image.elf)],
                               capture_output=True, text=True, check=True).stdout.splitlines():
        parts = line.split()
        if len(parts) == 3 and parts[1] in "tTwW" and parts[2] not in sizes:
            later = [a for a in starts if a > int(parts[0], 16)]
            sizes[parts[2]] = later[0] - int(parts[0], 16) if later else 0
    _frames, calls = disassembled_calls(image)
    firmware = _firmware_functions(image)
    seen: set[str] = set()
    todo = [e for e in image.entry_points if e in calls]
    while todo:
        name = todo.pop()
        if name in seen:
            continue
        seen.add(name)
        todo.extend(calls.get(name, ()))
    return {name: sizes.get(name, 0) for name in sorted(seen - firmware)}


def _firmware_functions(image: Image) -> set[str]:
    """The functions the firmware's own objects define."""
    names: set[str] = set()
    for obj in image.firmware_objects:
        out = subprocess.run([_need("arm-none-eabi-nm"), str(obj)], capture_output=True,
                             text=True, check=True).stdout
        names |= {p[2] for p in (line.split() for line in out.splitlines())
                  if len(p) == 3 and p[1] in "tTwW"}
    return names


def worst_stack_bytes(image: Image) -> tuple[int, list[str]]:
    """Deepest stack over the entry points' call graph, from GCC's call-graph/stack files.

    Returns (bytes, the path). A function without GCC's stack information (libgcc's and
    picolibc's helpers) counts the stack its disassembly takes, and the calls GCC's call graph
    does not list (the helpers a 64-bit division or a structure copy calls) come from the
    disassembly (:func:`disassembled_calls`); a call through a function pointer counts as a call
    of any function the image links that an API object assigns to the member the call site
    names (:func:`indirect_targets`; GCC's call graph gives the call site's line and column);
    recursion does not occur (checked: a cycle raises).
    """
    usage: dict[str, int] = {}
    calls: dict[str, set[str]] = {}
    sites: dict[tuple[str, str], list[str]] = {}
    for ci in image.directory.glob("*.ci"):
        text = ci.read_text(encoding="utf-8", errors="replace")
        for title, size in _CI_NODE.findall(text):
            usage[title] = max(usage.get(title, 0), int(size))
        for source, target, label in _CI_EDGE.findall(text):
            calls.setdefault(source, set()).add(target)
            if target.split(":")[-1] == _INDIRECT_CALL:
                sites.setdefault((source, target), []).append(label)

    def key(name: str) -> str:
        # Titles are "file.c:function" for defined functions and "function" for external ones.
        return name.split(":")[-1]

    by_name: dict[str, str] = {key(t): t for t in usage}
    by_place = {(Path(t.split(":")[0]).name, key(t)): t for t in usage if ":" in t}
    members = indirect_targets(image.interface_sources or tuple(
        c_build.source_dir() / name for name in c_build.FIRMWARE_SOURCES))
    # Only what the image links can be called (an API object --gc-sections dropped is never
    # reached: the four-wheel car's parts in the quarter car's image).
    linked = set(subprocess.run([_need("arm-none-eabi-nm"), str(image.elf)], capture_output=True,
                                text=True, check=True).stdout.split())

    def resolved_indirect(source: str, target: str) -> list[str]:
        found: set[str] = set()
        for label in sites.get((source, target), []):
            path, line, column = label.rsplit(":", 2)
            text = Path(path).read_text(encoding="utf-8").splitlines()[int(line) - 1]
            # The site's column is where its expression starts (an enclosing call's, for a
            # nested one): every interface member called from there on counts.
            named = [m for m in _CALLEE.findall(text, int(column) - 1) if m in members]
            if not named:
                raise BenchError(f"Expected a call through an interface's member at {label}, "
                                 f"but it reads {text.strip()!r}.")
            found |= {by_place[place] for m in named for place in members[m]
                      if place in by_place and place[1] in linked}
        return sorted(found)

    def deepest(node: str, seen: tuple[str, ...]) -> tuple[int, list[str]]:
        if node in seen:
            raise BenchError(f"Expected no recursion in the firmware, but {node} recurses.")
        best, path = 0, []
        for target in calls.get(node, ()):
            for resolved in (resolved_indirect(node, target) if key(target) == _INDIRECT_CALL
                             else [target if target in usage
                                   else by_name.get(key(target), target)]):
                depth, sub = deepest(resolved, (*seen, node))
                if depth > best:
                    best, path = depth, sub
        return usage.get(node, 0) + best, [key(node), *path]

    helper_frames, helper_calls = disassembled_calls(image)
    firmware = _firmware_functions(image)
    for title in list(usage):
        # The library calls the disassembly shows beside the call graph's own edges.
        extra = {t for t in helper_calls.get(key(title), ()) if t not in firmware}
        if extra:
            calls.setdefault(title, set()).update(extra)
    for name in {t for targets in helper_calls.values() for t in targets} - firmware:
        if name not in usage and name in helper_frames:
            usage[name] = helper_frames[name]
            calls.setdefault(name, set()).update(helper_calls.get(name, ()))
            by_name.setdefault(name, name)

    results = [deepest(by_name[e], ()) for e in image.entry_points if e in by_name]
    if not results:
        raise BenchError("Expected the firmware's entry points in GCC's call-graph files.")
    return max(results)
