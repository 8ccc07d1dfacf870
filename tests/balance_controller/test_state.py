"""The balance controller's state (core protocol: get_state/set_state): estimate, offsets, outputs."""

import math

import numpy as np

from fmus.balance_controller.core import BalanceController
from fmus.balance_controller.parameters import PARAMETER_SETS
from tests.balance_controller.test_core import inputs
from tests.state_helpers import check_core_state, check_refusals


def drive(core, k):
    front = 1.0 + math.sin(k / 3.0)
    core.step(inputs(phase=2 + (k // 7) % 2, fsr_left=(front, front, 2.0 - front, 1.2), com_x=0.02 * math.sin(k / 4.0)))
    return [float(v) for v in core.outputs().values()]


def make():
    return BalanceController(PARAMETER_SETS["simulation"], inputs())


def test_a_new_controller_continues_bit_for_bit():
    saved = check_core_state(make, drive, 9, 12)
    assert saved["ticks"] == 9 and saved["started"] and saved["offsets"]["ankle_pitch"] != 0.0


def test_a_broken_state_is_refused_naming_the_field_and_changes_nothing():
    check_refusals(make, drive, 5, [
        (lambda s: s.update(estimate=np.array([0.0, math.nan])), r"state.estimate = .* holds non-finite numbers"),
        (lambda s: s["outputs"].update({"q_ref.LAnklePitch": 3.0}), r"q_ref.LAnklePitch = 3.0 rad is outside"),
        (lambda s: s["parameters"].update(cop_front=0.01), r"other parameters"),
        (lambda s: s["offsets"].update(ankle_pitch="0"), r"state.offsets.ankle_pitch = '0' is not a number"),
        (lambda s: s.update(started=1), r"state.started = 1 is not a Boolean"),
    ])
