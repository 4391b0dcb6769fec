"""Fault times past what a run can last are refused when a fault is parsed, in one line.

The hostile pass found fault times of 1e308 getting through validation (``OverflowError`` in
``run``). The limit comes from the DBC's SimTime, never written here; the commands' refusals
are in ``tests/tools/cli/test_bounds.py``.
"""

from __future__ import annotations

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from abs_dbc import default_codec
from abs_link.fault_spec import FaultSpecError, max_fault_time_s, parse_fault
from abs_link.faults import ticks_of

SIM_TIME_MAX_S = default_codec().spec("PlantTruthKinematics").signals["SimTime"].maximum


def test_the_latest_fault_time_is_the_dbcs_simtime_maximum() -> None:
    assert max_fault_time_s() == SIM_TIME_MAX_S



@settings(max_examples=200, deadline=None)
@given(key=st.sampled_from(["from", "to", "for"]),
       seconds=st.floats(min_value=0.0, max_value=1e308, allow_nan=False,
                         allow_infinity=False))
def test_a_fault_time_is_accepted_exactly_within_the_longest_run(key: str,
                                                                 seconds: float) -> None:
    text = f"drop:WheelSpeed:{key}={seconds!r}"
    fits = seconds <= SIM_TIME_MAX_S and not (key in ("to", "for") and seconds == 0.0)
    if fits:
        spec = parse_fault(text)
        # Whatever was accepted, the fault model can hold as ticks.
        for value in (spec.from_s, spec.to_s):
            if value is not None:
                assert ticks_of(value, 1e-6) <= round(SIM_TIME_MAX_S * 1e6) + 1
    else:
        with pytest.raises(FaultSpecError) as caught:
            parse_fault(text)
        assert "\n" not in str(caught.value)
