"""The pass-through's state (core protocol: get_state/set_state): its outputs and step count."""

import math

from fmus.arm_passthrough.core import ArmPassThrough
from tests.state_helpers import check_core_state, check_refusals


def drive(core, k):
    core.step({"zmp": 0.0, "enable": False, "u_ff": 1.4 + 0.2 * math.sin(k / 5.0)})
    return list(core.outputs().values())


def test_a_new_pass_through_continues_bit_for_bit():
    saved = check_core_state(ArmPassThrough, drive, 7, 10)
    assert saved == {"outputs": {"arm_cmd": 1.4 + 0.2 * math.sin(6 / 5.0), "u": 0.0}, "ticks": 7}


def test_a_broken_state_is_refused_naming_the_field_and_changes_nothing():
    check_refusals(ArmPassThrough, drive, 3, [
        (lambda s: s["outputs"].update(arm_cmd=3.0), r"state.outputs.arm_cmd = 3.0 rad is outside the LShoulderPitch limits"),
        (lambda s: s["outputs"].update(u=0.1), r"state.outputs.u = 0.1 is not 0"),
        (lambda s: s.update(ticks="3"), r"state.ticks = '3' is not an integer"),
    ])
