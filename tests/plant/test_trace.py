"""Traces and summaries: byte-identical files, exact CSV round trip, seeded noise, node hooks."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import pytest

from abs_bench.runs.inprocess import run_inprocess
from abs_plant import (
    TRACE_DTYPE,
    EndReason,
    QuarterCarPlant,
    RunFinishedError,
    Scenario,
    SurfaceProfile,
    TraceRecorder,
    read_trace_csv,
    run_open_loop,
    summarize,
    write_summary_json,
    write_trace_csv,
    write_trace_npz,
)
from abs_plant.trace import CHUNK_ROWS, quarter_car_row, read_trace_npy, write_trace_npy

if TYPE_CHECKING:
    from conftest import Car

SUMMARY_KEYS = {
    "stopping_distance_m", "stop_time_s", "final_vehicle_speed_m_s", "final_wheel_speed_m_s",
    "steady_torque_nm", "end_reason", "missed_commands", "invalid_commands",
}


def _noisy_profile_scenario() -> Scenario:
    return Scenario(
        road=SurfaceProfile.parse("dry_asphalt,snow@20"),
        vehicle_speed_noise_m_s=0.05,
        wheel_speed_noise_rad_s=0.2,
        noise_seed=11,
        end_time_s=1.5,
    )


def _law(state: object) -> float:
    t = state.t_s  # type: ignore[attr-defined]
    return 4000.0 if (t % 0.2) < 0.1 else 300.0


def test_same_scenario_gives_byte_identical_files(tmp_path: Path) -> None:
    blobs = []
    for run in range(2):
        trace, summary = run_open_loop(_noisy_profile_scenario(), _law)
        write_trace_csv(trace, tmp_path / f"trace{run}.csv")
        write_summary_json(summary, tmp_path / f"summary{run}.json")
        blobs.append(((tmp_path / f"trace{run}.csv").read_bytes(),
                      (tmp_path / f"summary{run}.json").read_bytes()))
    assert blobs[0] == blobs[1]
    assert blobs[0][0].startswith(b"tick,t_s,vehicle_speed_m_s,")


def test_csv_round_trip_is_bit_exact(tmp_path: Path) -> None:
    trace, _ = run_open_loop(_noisy_profile_scenario(), _law)
    write_trace_csv(trace, tmp_path / "t.csv")
    loaded = read_trace_csv(tmp_path / "t.csv")
    assert loaded.dtype == TRACE_DTYPE
    for name in TRACE_DTYPE.names or ():
        np.testing.assert_array_equal(loaded[name], trace[name])
    # The final row carries no command: NaN, which numpy and pandas both read as missing.
    assert math.isnan(loaded["torque_cmd_nm"][-1])
    write_trace_npz(trace, tmp_path / "t.npz")
    with np.load(tmp_path / "t.npz") as npz:
        np.testing.assert_array_equal(npz["distance_m"], trace["distance_m"])


def test_noise_is_seeded_and_only_on_the_measurement() -> None:
    noisy, _ = run_open_loop(_noisy_profile_scenario(), _law)
    clean, _ = run_open_loop(
        _noisy_profile_scenario().replace(vehicle_speed_noise_m_s=0.0,
                                          wheel_speed_noise_rad_s=0.0), _law)
    other, _ = run_open_loop(_noisy_profile_scenario().replace(noise_seed=12), _law)
    # The truth does not depend on the noise.
    np.testing.assert_array_equal(noisy["vehicle_speed_m_s"], clean["vehicle_speed_m_s"])
    np.testing.assert_array_equal(clean["measured_vehicle_speed_m_s"], clean["vehicle_speed_m_s"])
    residual = noisy["measured_vehicle_speed_m_s"] - noisy["vehicle_speed_m_s"]
    assert np.std(residual) == pytest.approx(0.05, rel=0.1)
    assert abs(np.mean(residual)) < 0.01
    wheel_residual = noisy["measured_wheel_speed_rad_s"] - noisy["wheel_speed_rad_s"]
    assert np.std(wheel_residual[noisy["wheel_locked"] == 0]) == pytest.approx(0.2, rel=0.1)
    assert np.all(noisy["measured_wheel_speed_rad_s"] >= 0.0)  # clipped, never negative
    assert not np.array_equal(other["measured_vehicle_speed_m_s"],
                              noisy["measured_vehicle_speed_m_s"])


def test_summary_has_the_node_contract_and_hooks() -> None:
    trace, summary = run_open_loop(Scenario(), 4000.0)
    assert set(summary) >= SUMMARY_KEYS
    assert summary["missed_commands"] == summary["invalid_commands"] == 0
    assert summary["end_reason"] == "stopped"
    assert summary["stop_time_s"] == summary["end_time_s"] == trace["t_s"][-1]
    assert summary["final_wheel_speed_m_s"] == 0.0
    # Steady torque: mean applied torque over the last 20 % of ticks, all at T_max here.
    assert summary["steady_torque_nm"] == pytest.approx(4000.0)
    json.dumps(summary)  # plain JSON types only
    hooked = summarize(trace, EndReason.STOPPED, 1.11, missed_commands=3, invalid_commands=2)
    assert (hooked["missed_commands"], hooked["invalid_commands"]) == (3, 2)
    interrupted = summarize(trace[:100], None, 1.11)
    assert interrupted["end_reason"] == "interrupted" and interrupted["stop_time_s"] is None


def test_trace_rows_follow_the_tick_protocol() -> None:
    trace, summary = run_open_loop(Scenario(end_time_s=0.05), 1000.0)
    assert len(trace) == 51  # ticks 0..49 with their command, then the final state
    np.testing.assert_array_equal(trace["tick"], np.arange(51))
    np.testing.assert_allclose(trace["t_s"], np.arange(51) * 0.001, rtol=0, atol=1e-15)
    assert np.all(trace["torque_cmd_nm"][:-1] == 1000.0)
    assert np.all(trace["pedal_demand_nm"] == 4000.0)
    assert summary["end_reason"] == "end_time"


def test_plant_refuses_to_step_after_the_end() -> None:
    plant = QuarterCarPlant(Scenario(end_time_s=0.002))
    plant.step((0.0,))
    plant.step((0.0,))
    assert plant.finished is EndReason.END_TIME
    with pytest.raises(RunFinishedError, match="end_time"):
        plant.step((0.0,))


def test_a_one_row_trace_reads_back_as_one_row(tmp_path: Path) -> None:
    # A run stopped at its first tick (a lost bus, a signal) leaves a trace of one row.
    plant = QuarterCarPlant(Scenario())
    recorder = TraceRecorder()
    recorder.record(quarter_car_row(plant, None))
    path = tmp_path / "one.csv"
    write_trace_csv(recorder.to_array(), path)
    back = read_trace_csv(path)
    assert back.shape == (1,) and back["tick"][0] == 0


def test_a_recorder_keeps_memory_bounded_and_loses_nothing() -> None:
    # Chunks of 3 rows: the first held, then everything in the scratch file, mapped.
    rows = [quarter_car_row(QuarterCarPlant(Scenario()), (float(k),)) for k in range(10)]
    seen: list[float] = []
    recorder = TraceRecorder(chunk_rows=3)
    recorder.on_chunk = lambda chunk: seen.extend(chunk["torque_cmd_nm"].tolist())
    for row in rows[:7]:
        recorder.record(row)
    recorder.extend(np.array(rows[7:], dtype=TRACE_DTYPE))
    trace = recorder.to_array()
    assert isinstance(trace, np.memmap) and len(recorder) == len(trace) == 10
    assert trace.tobytes() == np.array(rows, dtype=TRACE_DTYPE).tobytes()
    assert seen == [float(k) for k in range(10)]  # every row once, in order
    small = TraceRecorder()
    small.record(rows[0])
    assert not isinstance(small.to_array(), np.memmap)  # a short trace stays in memory


def test_csv_and_npy_are_written_chunk_by_chunk_with_the_same_bytes(tmp_path: Path) -> None:
    trace = np.zeros(CHUNK_ROWS * 2 + 5, dtype=TRACE_DTYPE)
    trace["tick"] = np.arange(len(trace))
    trace["slip"] = np.linspace(0.0, 1.0, len(trace))
    trace["torque_cmd_nm"][-1] = math.nan
    write_trace_csv(trace, tmp_path / "t.csv")
    names = trace.dtype.names or ()
    whole = "\n".join([",".join(names), *(",".join(map(repr, row)) for row in trace.tolist())])
    assert (tmp_path / "t.csv").read_text(encoding="ascii") == whole + "\n"
    write_trace_npy(trace, tmp_path / "t.npy")
    back = read_trace_npy(tmp_path / "t.npy")
    assert back.tobytes() == trace.tobytes() and back.dtype == TRACE_DTYPE
    with pytest.raises(OSError, match="columns"):
        read_trace_npy(tmp_path / "t.npy", np.dtype([("tick", np.int64)]))


def test_every_vehicle_s_trace_is_the_same_bytes_again_and_reads_back_exactly(
        tmp_path: Path, car: Car) -> None:
    scenario = car.scenario(wheel_speed_noise_rad_s=0.2, noise_seed=11, end_time_s=0.6)
    blobs = []
    for run in range(2):
        result = run_inprocess(scenario, None, open_loop_torque_nm=lambda t: 3000.0 * (t > 0.1))
        write_trace_csv(result.trace, tmp_path / f"trace{run}.csv")
        blobs.append((tmp_path / f"trace{run}.csv").read_bytes())
    assert blobs[0] == blobs[1]
    loaded = read_trace_csv(tmp_path / "trace0.csv", car.entry.trace_dtype)
    assert loaded.tobytes() == np.asarray(result.trace).tobytes()
    measured = [n for n in loaded.dtype.names or () if n.startswith("measured_wheel_speed")]
    truth = [n.removeprefix("measured_") for n in measured]
    assert all(np.any(loaded[m] != loaded[t]) for m, t in zip(measured, truth, strict=True))
