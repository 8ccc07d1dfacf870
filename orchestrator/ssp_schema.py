"""Validation of SSD and SSV files against the SSP 1.0 XML schemas that ship with FMPy."""

from __future__ import annotations

import io
import re
from functools import lru_cache
from pathlib import Path

from lxml import etree

from .errors import UserError

SSD = "http://ssp-standard.org/SSP1/SystemStructureDescription"
SSC = "http://ssp-standard.org/SSP1/SystemStructureCommon"
SSV = "http://ssp-standard.org/SSP1/SystemStructureParameterValues"
OSP = "http://opensimulationplatform.com/SSP/OSPAnnotations"        # libcosim's annotations
OMS = "https://raw.githubusercontent.com/OpenModelica/OMSimulator/master/schema/oms.xsd"
NS = {"ssd": SSD, "ssc": SSC, "ssv": SSV, "osp": OSP, "oms": OMS}
PREFIXES = {uri: prefix for prefix, uri in NS.items()}

SSD_SCHEMA = "SystemStructureDescription.xsd"
SSV_SCHEMA = "SystemStructureParameterValues.xsd"


def schema_dir() -> Path:
    import fmpy

    return Path(fmpy.__file__).parent / "ssp" / "schema"


@lru_cache(maxsize=None)
def _schema(name: str) -> etree.XMLSchema:
    return etree.XMLSchema(etree.parse(str(schema_dir() / name)))


def parse_xml(path: Path) -> etree._ElementTree:
    """The parsed file; a file that is missing, unreadable or not well-formed XML is a UserError."""
    if not path.is_file():
        raise UserError(f"{path}: file not found")
    try:
        data = path.read_bytes()
    except OSError as error:
        raise UserError(f"{path}: cannot read it: {error.strerror}") from None
    try:
        # parsed from memory, not from the path: libxml2 then reports a bad byte as a syntax error
        # with its line, where etree.parse(path) raises a bare OSError
        return etree.parse(io.BytesIO(data), base_url=str(path))
    except etree.XMLSyntaxError as error:
        line, message = error.lineno or 0, error.msg
        if "encoding" in message.lower():
            line, message = _bad_byte(data) or (line, message)
        raise UserError(f"{path}:{line}: not well-formed XML: {message}") from None


def _bad_byte(data: bytes) -> tuple[int, str] | None:
    """(line, 'byte 0xff at column 34 is not UTF-8 ...') for the first byte that is not in the
    file's encoding (its declared one, else UTF-8)."""
    declared = re.match(rb"\s*<\?xml[^>]*encoding=[\"']([A-Za-z0-9._-]+)[\"']", data)
    encoding = declared.group(1).decode() if declared else "UTF-8"
    try:
        data.decode(encoding)
        return None
    except LookupError:
        return 1, f"unknown encoding {encoding!r} in the XML declaration"
    except UnicodeDecodeError as error:
        line = data.count(b"\n", 0, error.start) + 1
        column = error.start - (data.rfind(b"\n", 0, error.start) + 1) + 1
        said = "the encoding it declares" if declared else "XML's default without an encoding declaration"
        return line, f"byte 0x{data[error.start]:02x} at column {column} is not {encoding} ({said})"


def schema_problems(tree: etree._ElementTree, schema: str) -> list[tuple[int, str]]:
    """(line, message) for every violation of `schema` (empty when the file is valid)."""
    validator = _schema(schema)
    if validator.validate(tree):
        return []
    return [(e.line, _short_names(e.message)) for e in validator.error_log]


def _short_names(message: str) -> str:
    """'{http://ssp-standard.org/SSP1/SystemStructureDescription}Connector' -> 'ssd:Connector'."""
    for uri, prefix in PREFIXES.items():
        message = message.replace(f"{{{uri}}}", f"{prefix}:")
    return message


def validate(path: Path, schema: str) -> etree._ElementTree:
    """Parse and validate `path`; raise a UserError naming the file, line and element."""
    tree = parse_xml(path)
    problems = schema_problems(tree, schema)
    if problems:
        line, message = problems[0]
        more = f" (and {len(problems) - 1} more problems)" if len(problems) > 1 else ""
        raise UserError(f"{path}:{line}: does not follow the SSP 1.0 schema {schema}: {message}{more}")
    return tree
