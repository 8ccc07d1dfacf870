"""Serialised FMU state: bytes that only a data decoder reads (no pickle, no eval, no code).

    bytes = header (HEADER_SIZE bytes, little-endian) + payload

    header:  magic       8 bytes   b"NKFMUST\\0"
             format      uint32    FORMAT_VERSION
             crc32       uint32    CRC-32 (zlib's) of the payload
             length      uint64    payload bytes
             guid        64 bytes  the FMU's GUID, UTF-8, NUL-padded
             model       64 bytes  its model identifier, UTF-8, NUL-padded
    payload: uint64 n, then a JSON document of n bytes (UTF-8, strict: no NaN literals),
             zero-padded to a multiple of 8, then the arrays' raw little-endian buffers,
             each zero-padded to a multiple of 8.

The JSON document is {"tree": ..., "arrays": [[offset, nbytes], ...]}: `tree` is the plain
data (dicts with string keys, lists, strings, ints, floats, bools, None); an array in it is
{"$array": i, "dtype": "<f8", "shape": [...]}, its bytes the i-th entry of `arrays`
(offsets from the first buffer), and a float that JSON cannot write is
{"$float": "nan" | "inf" | "-inf"}. Keys starting with "$" are reserved. Floats round-trip
exactly (JSON numbers as Python's repr; arrays bit for bit).

numpy is imported only for a state that holds arrays (the PID's and the pass-through's FMUs
run without it). The status shim (fmus/fmu_build/status_shim.c) checks the header itself before the bytes
reach Python; `decode` checks it again and everything else, and raises `StateFormatError`
for anything that is not exactly this format.
"""

from __future__ import annotations

import json
import math
import struct
import sys
import zlib
from typing import Any

MAGIC = b"NKFMUST\x00"
FORMAT_VERSION = 1
HEADER = struct.Struct("<8sIIQ64s64s")
HEADER_SIZE = HEADER.size                  # 152
NAME_FIELD = 64                            # bytes of the guid and model fields
_LENGTH = struct.Struct("<Q")
_ALIGN = 8
_DTYPES = ("<f8", "<f4", "<i8", "<i4", "<u8", "<u4", "|u1", "|b1")   # numpy's dtype.str
_NON_FINITE = {"nan": math.nan, "inf": math.inf, "-inf": -math.inf}
_MAX_DIMENSIONS = 32


class StateFormatError(ValueError):
    """Bytes that are not a serialised state of this format, or data that cannot be one."""


def _padded(n: int) -> int:
    return -n % _ALIGN


def _name_field(text: str, what: str) -> bytes:
    raw = text.encode("utf-8")
    if len(raw) >= NAME_FIELD:
        raise StateFormatError(f"{what} {text!r} is longer than {NAME_FIELD - 1} bytes")
    return raw.ljust(NAME_FIELD, b"\0")


# --- encoding ----------------------------------------------------------------------------------
def encode(tree: Any, *, guid: str, model_identifier: str) -> bytes:
    """The bytes of plain data `tree` (see the module docstring); StateFormatError names the
    first thing in it that is not plain data."""
    buffers: list[bytes] = []
    table: list[list[int]] = []
    offset = 0
    np = sys.modules.get("numpy")      # not imported: the tree holds no arrays
    ndarray = np.ndarray if np is not None else None

    def plain(value: Any, path: str) -> Any:
        nonlocal offset
        kind = type(value)
        if value is None or kind is bool or kind is int or kind is str:
            return value
        if kind is float:
            return value if math.isfinite(value) else {"$float": repr(value)}
        if kind is dict:
            out = {}
            for key, item in value.items():
                if type(key) is not str or key.startswith("$"):
                    raise StateFormatError(f"state field {path}: key {key!r} is not a string without a leading '$'")
                out[key] = plain(item, f"{path}.{key}")
            return out
        if kind is list:
            return [plain(item, f"{path}[{i}]") for i, item in enumerate(value)]
        if kind is ndarray:
            little = value.dtype.newbyteorder("<") if value.dtype.byteorder == ">" else value.dtype
            if little.str not in _DTYPES:
                raise StateFormatError(f"state field {path}: arrays of dtype {value.dtype} are not state data")
            raw = np.ascontiguousarray(value, dtype=little).tobytes()
            index = len(buffers)
            buffers.append(raw + b"\0" * _padded(len(raw)))
            table.append([offset, len(raw)])
            offset += len(buffers[-1])
            return {"$array": index, "dtype": little.str, "shape": list(value.shape)}
        raise StateFormatError(f"state field {path} = {value!r:.80} ({kind.__name__}) is not plain data")

    document = json.dumps({"tree": plain(tree, "state"), "arrays": table}, allow_nan=False,
                          separators=(",", ":")).encode("utf-8")
    payload = b"".join([_LENGTH.pack(len(document)), document, b"\0" * _padded(len(document)), *buffers])
    header = HEADER.pack(MAGIC, FORMAT_VERSION, zlib.crc32(payload), len(payload),
                         _name_field(guid, "guid"), _name_field(model_identifier, "model identifier"))
    return header + payload


# --- decoding ----------------------------------------------------------------------------------
def read_header(data: bytes) -> tuple[int, str, str]:
    """(format, guid, model identifier) of serialised state bytes, after checking magic,
    length and CRC-32; StateFormatError otherwise."""
    if len(data) < HEADER_SIZE:
        raise StateFormatError(f"{len(data)} bytes are too short for a serialised FMU state "
                               f"(its header alone has {HEADER_SIZE})")
    magic, version, crc, length, guid, model = HEADER.unpack_from(data)
    if magic != MAGIC:
        raise StateFormatError("these bytes are not a serialised FMU state of this project (wrong magic "
                               f"{magic!r})")
    if version != FORMAT_VERSION:
        raise StateFormatError(f"state format {version}, this FMU reads format {FORMAT_VERSION}")
    if length != len(data) - HEADER_SIZE:
        raise StateFormatError(f"the header announces {length} payload bytes, there are {len(data) - HEADER_SIZE} "
                               "(truncated or padded)")
    if zlib.crc32(memoryview(data)[HEADER_SIZE:]) != crc:
        raise StateFormatError("the payload's CRC-32 does not match its header (corrupted)")
    return version, _name_of(guid, "guid"), _name_of(model, "model identifier")


def _name_of(field: bytes, what: str) -> str:
    raw = field.rstrip(b"\0")
    if b"\0" in raw:
        raise StateFormatError(f"the header's {what} field is not NUL-padded text")
    try:
        return raw.decode("utf-8")
    except UnicodeDecodeError:
        raise StateFormatError(f"the header's {what} field is not UTF-8") from None


def _reject_constant(name: str) -> None:
    raise StateFormatError(f"the state's JSON holds the literal {name} (non-finite floats are tagged)")


def decode(data: bytes) -> tuple[str, str, Any]:
    """(guid, model identifier, tree) of serialised state bytes; StateFormatError for anything
    else than exactly the format of `encode` (garbage, truncation, a wrong dtype, arrays that
    do not match their table)."""
    try:
        return _decode(bytes(data))
    except RecursionError:
        raise StateFormatError("the state's JSON document is nested too deeply") from None


def _decode(data: bytes) -> tuple[str, str, Any]:
    _, guid, model = read_header(data)
    payload = memoryview(data)[HEADER_SIZE:]
    if len(payload) < _LENGTH.size:
        raise StateFormatError("the payload is too short to hold its JSON length")
    (n,) = _LENGTH.unpack_from(payload)
    start = _LENGTH.size
    area = start + n + _padded(n)
    if area > len(payload):
        raise StateFormatError(f"the JSON document of {n} bytes runs past the payload's {len(payload)}")
    try:
        document = json.loads(bytes(payload[start:start + n]).decode("utf-8"), parse_constant=_reject_constant)
    except (UnicodeDecodeError, json.JSONDecodeError) as error:
        raise StateFormatError(f"the state's JSON document does not parse: {error}") from None
    if type(document) is not dict or set(document) != {"tree", "arrays"}:
        raise StateFormatError("the state's JSON document is not {\"tree\": ..., \"arrays\": [...]}")
    buffers = payload[area:]
    table = _checked_table(document["arrays"], len(buffers))
    used: list[bool] = [False] * len(table)

    def restore(value: Any, path: str) -> Any:
        kind = type(value)
        if kind is dict:
            if "$array" in value:
                return array(value, path)
            if "$float" in value:
                if set(value) != {"$float"} or value["$float"] not in _NON_FINITE:
                    raise StateFormatError(f"state field {path}: a malformed non-finite float {value!r:.80}")
                return _NON_FINITE[value["$float"]]
            if any(key.startswith("$") for key in value):
                raise StateFormatError(f"state field {path}: reserved key in {sorted(value)!r:.80}")
            return {key: restore(item, f"{path}.{key}") for key, item in value.items()}
        if kind is list:
            return [restore(item, f"{path}[{i}]") for i, item in enumerate(value)]
        return value            # str, int, float, bool, None: what json.loads makes

    def array(ref: dict, path: str) -> np.ndarray:
        if set(ref) != {"$array", "dtype", "shape"}:
            raise StateFormatError(f"state field {path}: an array reference needs exactly $array, dtype, shape")
        index, dtype, shape = ref["$array"], ref["dtype"], ref["shape"]
        if type(index) is not int or not 0 <= index < len(table) or used[index]:
            raise StateFormatError(f"state field {path}: array {index!r} is not an unused entry of the "
                                   f"{len(table)} in the table")
        if type(dtype) is not str or dtype not in _DTYPES:
            raise StateFormatError(f"state field {path}: dtype {dtype!r:.40} is not one of {sorted(_DTYPES)}")
        import numpy as np
        if (type(shape) is not list or len(shape) > _MAX_DIMENSIONS
                or not all(type(d) is int and d >= 0 for d in shape)):
            raise StateFormatError(f"state field {path}: shape {shape!r:.80} is not a list of sizes >= 0")
        kind = np.dtype(dtype)
        offset, nbytes = table[index]
        if math.prod(shape) * kind.itemsize != nbytes:
            raise StateFormatError(f"state field {path}: shape {shape} of {dtype} needs "
                                   f"{math.prod(shape) * kind.itemsize} bytes, the table gives {nbytes}")
        used[index] = True
        values = np.frombuffer(buffers, dtype=kind, count=math.prod(shape), offset=offset).reshape(shape)
        if kind.kind == "b" and values.view(np.uint8).max(initial=0) > 1:
            raise StateFormatError(f"state field {path}: a Boolean array holds bytes other than 0 and 1")
        return values.astype(kind.newbyteorder("="), copy=True)

    tree = restore(document["tree"], "state")
    if not all(used):
        raise StateFormatError(f"the table lists {len(table)} arrays, the tree uses {sum(used)}")
    return guid, model, tree


def _checked_table(table: Any, area: int) -> list[tuple[int, int]]:
    """The array table, each entry at the next 8-byte boundary, together exactly `area` bytes."""
    if type(table) is not list:
        raise StateFormatError("the state's array table is not a list")
    checked, expected = [], 0
    for i, entry in enumerate(table):
        if (type(entry) is not list or len(entry) != 2 or not all(type(v) is int for v in entry)
                or entry[0] != expected or entry[1] < 0):
            raise StateFormatError(f"array table entry {i} = {entry!r:.60} is not [offset {expected}, nbytes >= 0]")
        checked.append((entry[0], entry[1]))
        expected += entry[1] + _padded(entry[1])
    if expected != area:
        raise StateFormatError(f"the arrays take {expected} bytes, the payload holds {area} after the JSON "
                               "(truncated, or an array count mismatch)")
    return checked
