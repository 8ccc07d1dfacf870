"""state_codec: plain data round-trips bit for bit; anything else is refused, and nothing in the
bytes is ever executed (fmu_runtime/state_codec.py)."""

from __future__ import annotations

import json
import math
import os
import pickle
import struct
import zlib

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from fmus.fmu_runtime import state_codec
from fmus.fmu_runtime.state_codec import HEADER, HEADER_SIZE, StateFormatError, decode, encode
from tests.state_helpers import assert_same_state


def encoded(tree, guid="1234-guid", model="echo"):
    return encode(tree, guid=guid, model_identifier=model)


def parts(data: bytes) -> tuple[bytes, dict, bytes]:
    """(header, JSON document, array area) of serialised bytes."""
    payload = data[HEADER_SIZE:]
    (n,) = struct.unpack_from("<Q", payload)
    return data[:HEADER_SIZE], json.loads(payload[8:8 + n]), payload[8 + n + (-n % 8):]


def resealed(header: bytes, document: dict | bytes, area: bytes = b"") -> bytes:
    """Bytes of a changed document with a header whose length and CRC-32 fit again: what only
    the decoder's own checks can refuse."""
    text = document if isinstance(document, bytes) else json.dumps(document).encode()
    payload = struct.pack("<Q", len(text)) + text + b"\0" * (-len(text) % 8) + area
    magic, version, _, _, guid, model = HEADER.unpack(header)
    return HEADER.pack(magic, version, zlib.crc32(payload), len(payload), guid, model) + payload


# --- round trips ---------------------------------------------------------------------------------
def test_every_kind_of_plain_data_round_trips_bit_for_bit():
    tree = {
        "floats": [0.0, -0.0, 1.5, 5e-324, -1.7976931348623157e308, 0.1 + 0.2, math.inf, -math.inf],
        "ints": [0, -1, 2 ** 127 + 3, -(2 ** 70)], "bools": [True, False], "none": None, "text": "ünï ✓ \"q\"",
        "nested": {"a": {"b": [[], {}, [1, [2.5]]]}},
        "arrays": [np.arange(6, dtype=np.float64).reshape(2, 3), np.array(3.25), np.zeros((0, 4)),
                   np.array([1, -2], dtype=np.int64), np.array([7], dtype=np.int32),
                   np.array([2 ** 63], dtype=np.uint64), np.array([1, 0, 1], dtype=bool),
                   np.array([np.nan, -np.inf, 1e-310]), np.array([255], dtype=np.uint8),
                   np.array([1.5], dtype=np.float32)],
    }
    assert_same_state(decode(encoded(tree))[2], tree)


def test_nan_survives_as_nan_and_the_document_is_strict_json():
    data = encoded({"x": math.nan, "y": [math.inf]})
    _, document, _ = parts(data)
    assert document["tree"] == {"x": {"$float": "nan"}, "y": [{"$float": "inf"}]}
    back = decode(data)[2]
    assert math.isnan(back["x"]) and back["y"] == [math.inf]


def test_arrays_are_copied_out_little_endian_and_writable():
    big_endian = np.array([1.0, 2.0], dtype=">f8")
    strided = np.arange(10.0)[::3]
    back = decode(encoded({"a": big_endian, "b": strided}))[2]
    assert back["a"].dtype == np.float64 and back["a"].tolist() == [1.0, 2.0]
    assert back["b"].tolist() == [0.0, 3.0, 6.0, 9.0]
    back["a"][0] = 5.0                                  # an array of its own, not a view of the bytes
    _, _, area = parts(encoded({"a": big_endian}))
    assert area[:8] == struct.pack("<d", 1.0)


def test_header_names_the_fmu():
    data = encoded({"k": 1}, guid="0f1e-guid", model="nao_plant")
    magic, version, crc, length, guid, model = HEADER.unpack(data[:HEADER_SIZE])
    assert (magic, version, length) == (b"NKFMUST\0", 1, len(data) - HEADER_SIZE)
    assert crc == zlib.crc32(data[HEADER_SIZE:])
    assert guid.rstrip(b"\0") == b"0f1e-guid" and model.rstrip(b"\0") == b"nao_plant"
    assert decode(data)[:2] == ("0f1e-guid", "nao_plant")


scalars = st.none() | st.booleans() | st.integers() | st.floats(allow_nan=False) | st.text(max_size=20)
arrays = st.sampled_from([np.float64, np.int64, np.uint8, np.bool_]).flatmap(
    lambda dtype: st.lists(st.integers(0, 200), max_size=12).map(lambda v: np.array(v).astype(dtype)))
trees = st.recursive(scalars | arrays, lambda inner: st.lists(inner, max_size=4)
                     | st.dictionaries(st.text(max_size=8).filter(lambda k: not k.startswith("$")), inner,
                                       max_size=4), max_leaves=30)


@settings(max_examples=200, deadline=None, derandomize=True)
@given(trees)
def test_random_plain_trees_round_trip(tree):
    assert_same_state(decode(encoded(tree))[2], tree)


@settings(max_examples=300, deadline=None, derandomize=True)
@given(st.binary(max_size=400), st.integers(0, 10_000))
def test_random_bytes_and_damaged_states_are_refused_cleanly(junk, where):
    with pytest.raises(StateFormatError):
        decode(junk)
    data = bytearray(encoded({"a": np.arange(5.0), "b": [1, "x"]}))
    data[where % len(data)] ^= 0x5A
    try:
        decode(bytes(data))
    except StateFormatError:
        pass                    # any other exception fails the test


# --- what encode refuses -----------------------------------------------------------------------------
@pytest.mark.parametrize("tree, message", [
    ({"x": (1, 2)}, r"state field state.x = \(1, 2\) \(tuple\) is not plain data"),
    ({"x": object()}, r"state.x = <object object"),
    ({"x": {3: 1}}, r"key 3 is not a string"),
    ({"$array": 0}, r"key '\$array' is not a string without a leading '\$'"),
    ({"x": np.float64(1.0)}, r"\(float64\) is not plain data"),
    ({"x": np.array([object()])}, r"arrays of dtype object are not state data"),
    ({"x": np.array([1j])}, r"arrays of dtype complex128"),
    ({"x": [{1, 2}]}, r"state.x\[0\] = \{1, 2\} \(set\)"),
])
def test_encode_refuses_what_is_not_plain_data(tree, message):
    with pytest.raises(StateFormatError, match=message):
        encoded(tree)


def test_an_overlong_guid_is_refused():
    with pytest.raises(StateFormatError, match="guid 'xxx"):
        encoded({}, guid="x" * 64)


# --- what decode refuses --------------------------------------------------------------------------------
GOOD = {"a": np.array([1.0, 2.0, 3.0]), "b": np.array([4, 5], dtype=np.int64), "c": 7}


def test_header_damage_is_refused():
    data = encoded(GOOD)
    with pytest.raises(StateFormatError, match="too short"):
        decode(data[:HEADER_SIZE - 1])
    with pytest.raises(StateFormatError, match="wrong magic"):
        decode(b"X" + data[1:])
    with pytest.raises(StateFormatError, match="state format 2, this FMU reads format 1"):
        decode(data[:8] + struct.pack("<I", 2) + data[12:])
    with pytest.raises(StateFormatError, match="truncated or padded"):
        decode(data[:-1])
    with pytest.raises(StateFormatError, match="truncated or padded"):
        decode(data + b"\0")
    flipped = bytearray(data)
    flipped[-3] ^= 1
    with pytest.raises(StateFormatError, match="CRC-32 does not match"):
        decode(bytes(flipped))


def test_every_truncation_is_refused():
    data = encoded(GOOD)
    for n in range(len(data)):
        with pytest.raises(StateFormatError):
            decode(data[:n])


def change(document: dict, path: tuple, value) -> dict:
    target = document
    for key in path[:-1]:
        target = target[key]
    target[path[-1]] = value
    return document


@pytest.mark.parametrize("path, value, message", [
    (("tree", "a", "dtype"), "<c16", r"dtype '<c16' is not one of"),
    (("tree", "a", "dtype"), "|O", r"dtype '\|O' is not one of"),
    (("tree", "a", "dtype"), "<i8", None),             # same size: fine, it is data
    (("tree", "a", "shape"), [4], r"shape \[4\] of <f8 needs 32 bytes, the table gives 24"),
    (("tree", "a", "shape"), [-3], r"is not a list of sizes >= 0"),
    (("tree", "a", "shape"), "3", r"is not a list of sizes"),
    (("tree", "b", "$array"), 0, r"array 0 is not an unused entry"),
    (("tree", "b", "$array"), 2, r"array 2 is not an unused entry of the 2"),
    (("tree", "b", "extra"), 1, r"exactly \$array, dtype, shape"),
    (("arrays",), [[0, 24]], r"the arrays take 24 bytes, the payload holds 40"),
    (("arrays",), [[0, 24], [24, 16], [40, 0]], r"the table lists 3 arrays, the tree uses 2"),
    (("arrays",), [[0, 24], [16, 16]], r"array table entry 1 = \[16, 16\] is not \[offset 24"),
    (("arrays",), [[0, 24], [24, 8]], r"the arrays take 32 bytes, the payload holds 40"),
    (("tree", "c"), {"$float": "1e5"}, r"a malformed non-finite float"),
    (("tree", "c"), {"$code": "os.system"}, r"reserved key"),
    (("tree",), None, r"the table lists 2 arrays, the tree uses 0"),
])
def test_documents_that_do_not_match_their_arrays_are_refused(path, value, message):
    header, document, area = parts(encoded(GOOD))
    data = resealed(header, change(document, path, value), area)
    if message is None:
        decode(data)
    else:
        with pytest.raises(StateFormatError, match=message):
            decode(data)


def test_an_unused_array_is_an_array_count_mismatch():
    header, document, area = parts(encoded(GOOD))
    document["tree"]["b"] = 1
    with pytest.raises(StateFormatError, match="the table lists 2 arrays, the tree uses 1"):
        decode(resealed(header, document, area))


@pytest.mark.parametrize("text, message", [
    (b'{"tree": NaN, "arrays": []}', "literal NaN"),
    (b'{"tree": 1, "arrays": []', "does not parse"),
    (b'\xff\xfe', "does not parse"),
    (b'[1, 2]', r'is not \{"tree"'),
    (b'{"tree": 1}', r'is not \{"tree"'),
    (b'{"tree": 1, "arrays": {}}', "table is not a list"),
    (b'{"tree": ' + b'[' * 100_000 + b']' * 100_000 + b', "arrays": []}', "nested too deeply"),
])
def test_json_that_is_not_a_state_document_is_refused(text, message):
    header = encoded({})[:HEADER_SIZE]
    with pytest.raises(StateFormatError, match=message):
        decode(resealed(header, text))


def test_a_boolean_array_of_other_bytes_is_refused():
    header, document, area = parts(encoded({"f": np.array([True, False])}))
    with pytest.raises(StateFormatError, match="bytes other than 0 and 1"):
        decode(resealed(header, document, b"\x02" + area[1:]))


class RunsACommand:
    def __init__(self, marker):
        self.marker = marker

    def __reduce__(self):
        return os.system, (f"touch {self.marker}",)


def test_a_pickle_is_never_unpickled(tmp_path):
    marker = tmp_path / "ran"
    crafted = pickle.dumps(RunsACommand(marker))
    with pytest.raises(StateFormatError, match="wrong magic|too short"):
        decode(crafted)
    header = encoded({})[:HEADER_SIZE]
    with pytest.raises(StateFormatError, match="does not parse"):
        decode(resealed(header, crafted))            # a valid header and CRC around it
    assert not marker.exists()
    assert state_codec.decode(encoded({"ok": 1}))[2] == {"ok": 1}
