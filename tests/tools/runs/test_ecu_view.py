"""The ECU's view in a trace is the bench's, read from the frames it sees, and does not depend on
the order in which the ECU sends its status and its command."""

from __future__ import annotations

import numpy as np
import pytest

from abs_bench.runs.controllers import make_ecu_app
from abs_bench.runs.ecu_view import EcuView
from abs_bench.runs.inprocess import run_inprocess
from abs_dbc import Frame, default_codec
from abs_dbc.vehicles import VEHICLES
from abs_dbc.vehicles import vehicle as vehicle_description
from abs_plant.driver import PedalProfile
from abs_plant.trace import CHUNK_ROWS
from abs_plant.vehicle import plant_vehicle

VIEWED = [name for name in VEHICLES if plant_vehicle(name).ecu_view]


class CommandFirst:
    """The real ECU application, its replies reordered: the command first, then the rest."""

    def __init__(self, ecu: object, command_id: int) -> None:
        self.ecu = ecu
        self.command_id = command_id
        self.reordered = 0

    def on_frame(self, frame: Frame) -> list[Frame]:
        replies: list[Frame] = self.ecu.on_frame(frame)  # type: ignore[attr-defined]
        first = [f for f in replies if f.arbitration_id == self.command_id]
        rest = [f for f in replies if f.arbitration_id != self.command_id]
        if first and rest and replies[0].arbitration_id != self.command_id:
            self.reordered += 1
        return first + rest


@pytest.mark.slow
@pytest.mark.parametrize("vehicle", VIEWED)
def test_the_ecu_view_does_not_depend_on_the_order_of_the_ecus_replies(vehicle: str) -> None:
    description = vehicle_description(vehicle)
    scenario = plant_vehicle(vehicle).scenario_type(end_time_s=0.5)
    as_sent = run_inprocess(scenario, make_ecu_app("flc-vzlc", 0.001, vehicle=vehicle))
    wrapper = CommandFirst(make_ecu_app("flc-vzlc", 0.001, vehicle=vehicle),
                           default_codec().frame_id(description.wire.message("command")))
    reordered = run_inprocess(scenario, wrapper)
    assert wrapper.reordered > 0  # the order did change (status frames came before)
    assert reordered.trace.tobytes() == as_sent.trace.tobytes()
    stamp = plant_vehicle(vehicle).ecu_view[0][0]
    assert np.count_nonzero(as_sent.trace[stamp] == as_sent.trace["tick"]) > 0  # a view at all


@pytest.mark.slow
@pytest.mark.parametrize("vehicle", VIEWED)
def test_the_view_filled_chunk_by_chunk_equals_the_view_of_the_whole_log(vehicle: str) -> None:
    # Longer than one chunk of the recorder (CHUNK_ROWS rows): the view crosses chunk edges.
    entry = plant_vehicle(vehicle)
    scenario = entry.scenario_type(end_time_s=(CHUNK_ROWS + 500) / 1000.0, initial_speed_m_s=35.0,
                                   pedal=PedalProfile.parse("0@0,150@0.1"))
    frames: list[Frame] = []
    result = run_inprocess(scenario, make_ecu_app("flc-vzlc", 0.001, vehicle=vehicle),
                           listener=lambda _t, frame, _sender: frames.append(frame))
    assert len(result.trace) > CHUNK_ROWS
    whole = np.array(result.trace)
    for column, _message, _signal in entry.ecu_view:
        whole[column] = -1 if column == entry.ecu_view[0][0] else 0
    EcuView(entry).feed_all(frames).fill(whole)
    assert whole.tobytes() == np.asarray(result.trace).tobytes()
