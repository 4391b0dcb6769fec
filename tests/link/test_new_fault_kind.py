"""A new fault kind is two entries, one per registry, and works at once everywhere faults go.

``truncate`` cuts a frame's last byte (a short DLC, as a transceiver that drops the tail
would): a contributor adds its :class:`abs_link.fault_spec.FaultKind` entry (its keys and the
campaign's levels) to :data:`abs_link.fault_spec.FAULT_KINDS` and its class to
``abs_link.faults._KINDS``. The test adds both and finds the kind in the spec language, the
fault campaign's case table and the link of each vehicle's closed loop, where the ECU judges the
short frames by its length check.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import pytest

from abs_bench.faults.campaign import campaign_cases, control_messages
from abs_bench.runs.inprocess import run_inprocess
from abs_dbc import Frame
from abs_link import fault_spec, faults
from abs_link.fault_spec import FaultKind, FaultSpecError, parse_fault, parse_faults

if TYPE_CHECKING:
    from conftest import Car

KIND = "truncate"


class _Truncate(faults._Fault):
    """Each hit frame loses its last byte."""

    def apply(self, frame: Frame, tick: int) -> list[Frame]:
        if self.hits():
            self.counts.record_hit(tick)
            return [Frame(frame.arbitration_id, frame.data[:-1])]
        return [frame]


@pytest.fixture
def added(monkeypatch: pytest.MonkeyPatch) -> None:
    """The two entries a contributor adds."""
    monkeypatch.setitem(fault_spec.FAULT_KINDS, KIND, FaultKind(("rate",), levels=(
        (KIND, "5 %", "truncate:{message}:rate=0.05:{t0}:seed=21"),
        (KIND, "burst 50 ms", "truncate:{message}:{t0}:for=50ms"))))
    monkeypatch.setitem(faults._KINDS, KIND, _Truncate)


def test_without_its_entry_the_kind_is_refused_by_name() -> None:
    with pytest.raises(FaultSpecError, match=r"Expected a fault kind among drop, .*'truncate'"):
        parse_fault("truncate:WheelSpeed")


@pytest.mark.usefixtures("added")
def test_the_spec_language_takes_the_new_kind_with_its_keys_only() -> None:
    spec = parse_fault("truncate:WheelSpeed:rate=0.5:from=1:seed=3")
    assert (spec.kind, spec.target, spec.rate, spec.from_s, spec.seed) == (
        KIND, "WheelSpeed", 0.5, 1.0, 3)
    with pytest.raises(FaultSpecError, match="Expected keys among rate, from, to, for, seed "
                                             "for truncate, but got 'by'"):
        parse_fault("truncate:WheelSpeed:by=2ms")


@pytest.mark.usefixtures("added")
def test_the_campaign_runs_the_new_kind_on_every_control_message(car: Car) -> None:
    messages = control_messages(car.name)
    cases = [c for c in campaign_cases(messages) if c.kind == KIND]
    assert [(c.target, c.level) for c in cases] == [
        (m, level) for m in messages for level in ("5 %", "burst 50 ms")]
    assert [c.target for c in campaign_cases(messages, quick=True) if c.kind == KIND] == list(
        messages)


@pytest.mark.usefixtures("added")
def test_the_ecu_faults_on_the_short_frames_by_their_length(car: Car) -> None:
    scenario = car.scenario(end_time_s=0.8, faults=parse_faults(
        [f"truncate:{car.tick_message}:from=0.5:for=50ms"]))
    app = car.ecu()
    codes: list[str] = []
    result = run_inprocess(scenario, app,
                           on_tick=lambda _plant: codes.append(app.core.outputs.fault_code.name))
    assert result.summary["faults"][0]["hit"] == 50
    assert codes[499] == "NONE" and codes[-1].endswith("_LENGTH"), (codes[499], codes[-1])
