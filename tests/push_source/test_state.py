"""The push source's state (core protocol: get_state/set_state): its parameters and step count."""

from fmus.push_source.core import PushParameters, PushSource
from tests.state_helpers import check_core_state, check_refusals

PULSE = PushParameters(start_time=0.05, duration=0.03, force_x=12.0, force_y=-4.0)


def drive(core, k):
    core.step({})
    return list(core.outputs().values())


def test_a_new_source_continues_bit_for_bit_through_the_pulse():
    saved = check_core_state(lambda: PushSource(PULSE), drive, 4, 8)
    assert saved == {"parameters": {"start_time": 0.05, "duration": 0.03, "force_x": 12.0, "force_y": -4.0},
                     "tick": 4}


def test_a_broken_state_is_refused_naming_the_field_and_changes_nothing():
    check_refusals(lambda: PushSource(PULSE), drive, 3, [
        (lambda s: s.update(tick=-1), r"state.tick = -1 is outside"),
        (lambda s: s["parameters"].update(force_x=1.0), r"state.parameters"),
        (lambda s: s.pop("tick"), r"tick"),
    ])
