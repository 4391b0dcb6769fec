"""The four-wheel car on Burckhardt's tyre (``tyre = "burckhardt"``): the compiled stepper bit for
bit with the Python one, the relaxation lag, the load degressivity's fixed-point pass, the
scenario field, and the paper's tyre left as it was.

Physical facts from :mod:`abs_plant.four_wheel_dynamics` and :mod:`abs_plant.tyre_laws`: the
slip the law sees follows the kinematic slip with the time constant σ/|v|; the load degressivity
is taken at the loads of a first closed-form pass, which differ little from the final ones.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from abs_bench.cli import main
from abs_plant.errors import ScenarioError
from abs_plant.four_wheel_car import FourWheelPlant
from abs_plant.four_wheel_dynamics import TRANSIENT0, evaluate
from abs_plant.four_wheel_scenario import FourWheelScenario
from abs_plant.four_wheel_tyre import combined_law_friction, load_degressivity
from abs_plant.tyre_laws import TyreParams


def _scenario(**changes: object) -> FourWheelScenario:
    mapping = FourWheelScenario().to_mapping()
    mapping.update({"pedal": "0", "end_time_s": 0.6, "initial_speed_m_s": 20.0,
                    "tyre": "burckhardt"}, **changes)
    return FourWheelScenario.from_mapping(mapping)


def _open_loop_rows(scenario: FourWheelScenario, stepper: str) -> np.ndarray:
    plant = FourWheelPlant(scenario, stepper=stepper)
    rows = []
    while plant.finished is None:
        # A torque that locks the wheels and releases them, the left side harder (yaw).
        torque = 3000.0 if (plant.tick // 60) % 2 == 0 else 0.0
        plant.step((torque, 0.8 * torque, 0.5 * torque, 0.4 * torque))
        s, m = plant.state, plant.measure()
        rows.append((s.speed_m_s, s.distance_m, s.lateral_offset_m, s.yaw_rate_rad_s,
                     *s.wheel_speed_rad_s, *s.normal_load_n, *s.friction, *s.wheel_locked,
                     s.accel_x_m_s2, m.accel_x_m_s2, *m.wheel_speeds_rad_s,
                     *plant._x[TRANSIENT0:]))
    return np.array(rows)


@pytest.mark.slow
@pytest.mark.parametrize("road", ["dry_asphalt,snow@7", "wet_asphalt/cobblestone"])
def test_the_compiled_stepper_equals_python_on_burckhardts_tyre(road: str) -> None:
    scenario = _scenario(surface=road, grade_pct="3,-6@5:2", accel_noise_m_s2=0.05,
                         wheel_speed_noise_rad_s=0.02)
    python = _open_loop_rows(scenario, "python")
    compiled = _open_loop_rows(scenario, "c")
    assert python.shape[0] == 600
    assert np.count_nonzero(python[:, 16:20]) > 0  # some wheel locked on the way
    assert python.tobytes() == compiled.tobytes()


def test_the_transient_slip_follows_the_kinematic_slip_with_sigma_over_v() -> None:
    scenario = _scenario(driver_steers=False)
    plant = FourWheelPlant(scenario, stepper="c")
    sigma = scenario.tyre_params.relaxation_length_m
    lag_s = sigma / scenario.initial_speed_m_s
    kinematic, transient = [], []
    for _ in range(200):
        plant.step((600.0, 600.0, 300.0, 300.0))
        kinematic.append(plant.state.slip[0])
        transient.append(plant._x[TRANSIENT0])
    # Early on the law sees much less slip than the wheel has; after many σ/v they agree.
    early = round(0.5 * lag_s / scenario.control_tick_s)
    assert transient[early] < 0.8 * kinematic[early]
    assert transient[-1] == pytest.approx(kinematic[-1], rel=2e-3)


def test_a_longer_relaxation_length_lags_the_friction_more() -> None:
    frictions = {}
    for sigma in (0.1, 0.6):
        scenario = _scenario(driver_steers=False,
                             tyre_params=TyreParams(relaxation_length_m=sigma).to_mapping())
        plant = FourWheelPlant(scenario, stepper="c")
        for _ in range(20):
            plant.step((900.0, 900.0, 400.0, 400.0))
        frictions[sigma] = plant.state.friction[0]
    assert frictions[0.6] < 0.7 * frictions[0.1]


def test_the_load_degressivity_is_taken_near_the_final_loads() -> None:
    plant = FourWheelPlant(_scenario(driver_steers=False), stepper="python")
    for _ in range(300):
        plant.step((1500.0, 1500.0, 600.0, 600.0))
    params = plant._params()
    forces = evaluate(plant._x, params)
    c5 = plant.scenario.tyre_params.load_coefficient_1_kn2
    assert c5 > 0.0
    assert forces.normal_load_n[0] > 1.3 * plant.car.static_load_n[0]  # braking moved load
    for i in range(4):
        speed = plant._x[0]
        surface = params.tyre.surfaces[i] if params.tyre is not None else None
        assert surface is not None
        unit, _ = combined_law_friction(plant._x[TRANSIENT0 + i], 0.0, 0.6, surface.c1,
                                        surface.c2, surface.c3, speed,
                                        plant.scenario.tyre_params.speed_coefficient_s_m)
        used = forces.friction_x[i] / unit
        final = load_degressivity(forces.normal_load_n[i], c5)
        assert used != 1.0
        # The friction the pass used is within 0.1 % of the one at the final loads.
        assert abs(used - final) < 1e-3


def test_the_paper_tyre_is_the_default_and_is_not_written() -> None:
    default = FourWheelScenario()
    assert default.tyre == "paper"
    assert "tyre" not in default.to_mapping() and "tyre_params" not in default.to_mapping()
    chosen = _scenario()
    again = FourWheelScenario.from_mapping(chosen.to_mapping())
    assert again == chosen and again.to_mapping()["tyre"] == "burckhardt"


@pytest.mark.parametrize("change, words", [
    ({"tyre": "pacejka"}, "Expected tyre among paper, burckhardt, but got 'pacejka'"),
    ({"tyre_params": {"relaxation_length_m": 0.0}}, "Expected relaxation_length_m > 0"),
    ({"tyre_params": {"sigma": 0.3}}, "tyre_params fields among"),
    ({"tyre_params": 3}, "Expected tyre_params as a table"),
])
def test_a_bad_tyre_is_one_line_naming_it(change: dict[str, object], words: str) -> None:
    with pytest.raises(ScenarioError) as info:
        _scenario(**change)
    assert words in str(info.value) and "\n" not in str(info.value)


def test_the_command_line_runs_the_four_wheel_car_on_burckhardts_tyre(tmp_path: Path) -> None:
    out = tmp_path / "run"
    assert main(["run", "--vehicle", "four-wheel", "--bus", "inprocess", "--tyre", "burckhardt",
                 "--end-time", "0.3", "--no-plots", "--quiet", "--out", str(out)]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["scenario"]["tyre"] == "burckhardt"
    assert summary["scenario"]["tyre_params"] == TyreParams().to_mapping()


def test_the_quarter_car_refuses_the_tyre_option(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["run", "--bus", "inprocess", "--tyre", "burckhardt"]) != 0
    err = capsys.readouterr().err
    assert "Traceback" not in err
    assert "Expected --tyre only with --vehicle four-wheel" in err
