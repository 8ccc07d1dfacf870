"""The push source's pulse, computed by hand: whole steps on the grid, fractions off it, the impulse."""

import math

import pytest

from fmus.push_source.core import FORCE_LIMIT, PushParameters, PushSource, covered
from fmus.nao_plant.core import PUSH_FORCE_LIMIT


def run(parameters, steps):
    source = PushSource(parameters)
    rows = []
    for _ in range(steps):
        rows.append(source.outputs())
        source.step({})
    return rows


def test_a_pulse_on_the_grid_is_full_force_for_exactly_its_steps():
    rows = run(PushParameters(start_time=2.5, duration=0.1, force_x=12.5, force_y=-3.0), 300)
    pushed = [k for k, row in enumerate(rows) if row["push.force.x"] != 0.0]
    assert pushed == list(range(250, 260))                    # t = 2.50 ... 2.59 s
    assert all(rows[k] == {"push.force.x": 12.5, "push.force.y": -3.0} for k in pushed)
    assert all(row == {"push.force.x": 0.0, "push.force.y": 0.0} for k, row in enumerate(rows) if k not in pushed)


def test_a_pulse_between_grid_points_gives_its_end_steps_the_share_they_cover():
    # 10 N from 0.025 s for 0.03 s: 0.025-0.03 (half of step 2), 0.03-0.05 (steps 3, 4), 0.05-0.055 (half of 5)
    rows = run(PushParameters(start_time=0.025, duration=0.03, force_x=10.0), 8)
    assert [row["push.force.x"] for row in rows] == pytest.approx([0, 0, 5.0, 10.0, 10.0, 5.0, 0, 0], abs=1e-9)
    # a pulse inside one step: its impulse in that step
    rows = run(PushParameters(start_time=0.012, duration=0.004, force_y=-50.0), 3)
    assert [row["push.force.y"] for row in rows] == pytest.approx([0.0, -20.0, 0.0], abs=1e-9)


@pytest.mark.parametrize("start, duration", [(2.5, 0.1), (1.9, 0.02), (0.333, 0.0417), (0.0, 0.005), (4.0, 0.0)])
def test_the_held_outputs_carry_the_pulses_impulse(start, duration):
    parameters = PushParameters(start_time=start, duration=duration, force_x=7.0, force_y=3.0)
    rows = run(parameters, 600)
    impulse = (sum(r["push.force.x"] for r in rows) * 0.01, sum(r["push.force.y"] for r in rows) * 0.01)
    assert impulse == pytest.approx(parameters.impulse, abs=1e-12)
    assert parameters.impulse == pytest.approx((7.0 * duration, 3.0 * duration))


def test_time_counts_whole_steps():
    source = PushSource(PushParameters(start_time=1.0))
    for _ in range(100):
        assert covered(source.parameters, source.tick) == 0.0
        source.step({})
    assert source.time == 1.0 and covered(source.parameters, source.tick) == 1.0   # 0.1 / 0.01 steps from here


def test_the_default_is_no_push_and_the_range_is_the_plants():
    assert all(row == {"push.force.x": 0.0, "push.force.y": 0.0} for row in run(PushParameters(), 50))
    assert FORCE_LIMIT == PUSH_FORCE_LIMIT


@pytest.mark.parametrize("field, value, message", [
    ("force_x", 250.0, r"parameter force_x = 250.0 N is outside \[-200.0, 200.0\]"),
    ("force_y", math.nan, r"parameter force_y = nan is not a finite number"),
    ("duration", -0.1, r"parameter duration = -0.1 s is outside \[0.0, 1000.0\]"),
    ("start_time", "2.5", r"parameter start_time = '2.5' is not a finite number"),
])
def test_bad_parameters_are_refused_naming_them(field, value, message):
    with pytest.raises(ValueError, match=message):
        PushParameters(**{field: value})


def test_it_has_no_inputs():
    with pytest.raises(ValueError, match=r"push_source has no inputs; got \['zmp'\]"):
        PushSource().step({"zmp": 0.0})
