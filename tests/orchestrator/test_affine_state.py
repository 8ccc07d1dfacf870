"""The affine test core's state (core protocol: get_state/set_state)."""

import importlib
import math

import pytest

from tests.state_helpers import check_core_state, check_refusals


@pytest.fixture(scope="module")
def affine_core(fixture_package):
    return importlib.import_module(f"{fixture_package[1]}.affine.core")


def drive(core, k):
    core.step({"u": math.sin(k / 3.0), "level": k * 7, "flag": k % 3 == 0})
    return [float(v) for v in core.outputs().values()]


def test_a_new_affine_core_continues_bit_for_bit(affine_core):
    parameters = affine_core.AffineParameters(a=0.9, b=0.5, c=0.1, y0=1.0)
    saved = check_core_state(lambda: affine_core.Affine(parameters), drive, 5, 8)
    assert saved["count"] == 5 and saved["level"] == 28 and saved["flag"] is False


def test_a_broken_state_is_refused_naming_the_field_and_changes_nothing(affine_core):
    parameters = affine_core.AffineParameters(a=0.9, b=0.5)
    check_refusals(lambda: affine_core.Affine(parameters), drive, 4, [
        (lambda s: s["parameters"].update(a=1.0), r"other parameters: a = 1.0 \(here 0.9\)"),
        (lambda s: s.update(count=-1), r"state.count = -1 is outside"),
        (lambda s: s.update(level=1.5), r"state.level = 1.5 is not an integer"),
        (lambda s: s.update(flag=1), r"state.flag = 1 is not a Boolean"),
    ])
