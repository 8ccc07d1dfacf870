"""The results as CSV: `time`, then one column per recorded output `<component>.<variable>`.

Columns are the Real outputs (components in SSD order), then the Integer, then the
Boolean ones (as 0/1). Reals are written with `repr`, which reads back bit-identical.
Units go to a sidecar `<name>.units.json` so the CSV stays plain. Every row is flushed
when written: after a failure (or a crash) the file is complete up to the last step.
"""

from __future__ import annotations

import fnmatch
import json
from pathlib import Path
from typing import Sequence

import numpy as np

from .errors import UserError
from .resolve import Variable


def units_path(csv: Path) -> Path:
    return csv.with_name(csv.stem + ".units.json")


def select(variables: dict[str, list[Variable]], patterns: Sequence[str] | None) -> dict[str, np.ndarray]:
    """Per type, the indices of the outputs whose column matches one of `patterns` (all if None)."""
    chosen = {}
    for kind, vs in variables.items():
        chosen[kind] = np.array([i for i, v in enumerate(vs)
                                 if patterns is None or any(fnmatch.fnmatchcase(v.column, p) for p in patterns)],
                                dtype=np.intp)
    if patterns is not None and not any(len(c) for c in chosen.values()):
        raise UserError(f"no output matches {list(patterns)}")
    return chosen


class Recorder:
    def __init__(self, csv: Path, variables: dict[str, list[Variable]], patterns: Sequence[str] | None = None) -> None:
        self.path = Path(csv)
        self._chosen = select(variables, patterns)
        self._every = {kind: len(idx) == len(variables[kind]) for kind, idx in self._chosen.items()}
        self.columns = [variables[kind][i] for kind in variables for i in self._chosen[kind]]
        units = {"time": "s", **{v.column: v.unit for v in self.columns}}
        try:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            units_path(self.path).write_text(json.dumps(units, indent=1) + "\n")
            self._file = self.path.open("w", newline="")
            self._file.write(",".join(["time", *(v.column for v in self.columns)]) + "\n")
            self._file.flush()
        except OSError as error:
            raise UserError(f"{error.filename or self.path}: cannot write the results: {error.strerror}") from None
        self.rows = 0

    def _values(self, kind: str, array: np.ndarray) -> list:
        return (array if self._every[kind] else array[self._chosen[kind]]).tolist()

    def record(self, time: float, reals: np.ndarray, integers: np.ndarray, booleans: np.ndarray) -> None:
        cells = [repr(time)]
        cells += map(repr, self._values("Real", reals))
        cells += map(str, self._values("Integer", integers))
        cells += map(str, self._values("Boolean", booleans))
        self._file.write(",".join(cells) + "\n")
        self._file.flush()
        self.rows += 1

    def close(self) -> None:
        if not self._file.closed:
            self._file.close()

    def __enter__(self) -> "Recorder":
        return self

    def __exit__(self, *exc) -> None:
        self.close()
