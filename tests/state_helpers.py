"""Checks shared by the core state tests (the core protocol's get_state/set_state).

`check_core_state` runs the protocol's promise on one core: step N, get_state, step M more and
record; a new core from the same parameters takes the state (after the serializer's round trip
too) and steps the same M outputs, bit for bit. `check_refusals` gives a stepped core broken
states: each is refused with a ValueError naming the field, and the core afterwards steps as an
identical core that never saw them.
"""

from __future__ import annotations

import copy
import struct
from typing import Any, Callable

import numpy as np
import pytest

from fmus.fmu_runtime import state_codec

Drive = Callable[[Any, int], list]           # (core, tick) -> the outputs after one step, as numbers


def assert_plain_data(tree: Any, path: str = "state") -> None:
    """Only dicts with string keys, lists, None, bools, ints, floats, strings and numeric numpy
    arrays; no string that names a folder (a path)."""
    kind = type(tree)
    if kind is dict:
        for key, value in tree.items():
            assert type(key) is str, f"{path}: key {key!r} is not a string"
            assert_plain_data(value, f"{path}.{key}")
    elif kind is list:
        for i, value in enumerate(tree):
            assert_plain_data(value, f"{path}[{i}]")
    elif kind is np.ndarray:
        assert tree.dtype.kind in "fiub", f"{path}: an array of {tree.dtype}"
    elif kind is str:
        assert "/" not in tree and "\\" not in tree, f"{path} = {tree!r} looks like a path"
    else:
        assert tree is None or kind in (bool, int, float), f"{path} = {tree!r} is a {kind.__name__}"


def assert_same_state(a: Any, b: Any, path: str = "state") -> None:
    """Equal plain data, floats and arrays bit for bit (same dtype and shape)."""
    assert type(a) is type(b), f"{path}: {type(a).__name__} != {type(b).__name__}"
    if type(a) is dict:
        assert a.keys() == b.keys(), f"{path}: keys {sorted(a)} != {sorted(b)}"
        for key in a:
            assert_same_state(a[key], b[key], f"{path}.{key}")
    elif type(a) is list:
        assert len(a) == len(b), f"{path}: {len(a)} != {len(b)} items"
        for i, (x, y) in enumerate(zip(a, b)):
            assert_same_state(x, y, f"{path}[{i}]")
    elif type(a) is np.ndarray:
        assert (a.dtype, a.shape) == (b.dtype, b.shape), f"{path}: {a.dtype}{a.shape} != {b.dtype}{b.shape}"
        assert a.tobytes() == b.tobytes(), f"{path}: the arrays differ"
    elif type(a) is float:
        assert struct.pack("<d", a) == struct.pack("<d", b), f"{path}: {a!r} != {b!r}"
    else:
        assert a == b, f"{path}: {a!r} != {b!r}"


def round_trip(tree: Any) -> Any:
    """The tree through state_codec's bytes and back."""
    guid, model, back = state_codec.decode(state_codec.encode(tree, guid="g", model_identifier="m"))
    assert (guid, model) == ("g", "m")
    return back


def rows_bytes(rows: list) -> bytes:
    return np.asarray(rows, dtype=float).tobytes()


def check_core_state(make_core: Callable[[], Any], drive: Drive, before: int, after: int) -> dict:
    """The protocol's promise (module docstring); returns the saved state."""
    core = make_core()
    for k in range(before):
        drive(core, k)
    saved = core.get_state()
    assert_plain_data(saved)
    kept = copy.deepcopy(saved)
    expected = [drive(core, k) for k in range(before, before + after)]
    assert_same_state(saved, kept)                     # stepping on does not change a taken state
    assert_same_state(round_trip(saved), saved)
    for state in (saved, round_trip(saved)):
        twin = make_core()
        twin.set_state(state)
        assert rows_bytes([drive(twin, k) for k in range(before, before + after)]) == rows_bytes(expected)
    core.set_state(saved)                              # and the core itself rolls back
    assert rows_bytes([drive(core, k) for k in range(before, before + after)]) == rows_bytes(expected)
    return saved


def check_refusals(make_core: Callable[[], Any], drive: Drive, before: int,
                   broken: list[tuple[Callable[[dict], None], str]]) -> None:
    """Each `change` of a copy of a stepped core's state is refused with a ValueError matching
    `message`, and changes nothing: the core then steps exactly as its untouched twin."""
    core, twin = make_core(), make_core()
    for k in range(before):
        drive(core, k)
        drive(twin, k)
    saved = core.get_state()
    for change, message in broken:
        state = copy.deepcopy(saved)
        change(state)
        with pytest.raises(ValueError, match=message):
            core.set_state(state)
    assert rows_bytes([drive(core, k) for k in range(before, before + 3)]) == \
        rows_bytes([drive(twin, k) for k in range(before, before + 3)])
