"""Parameter spaces of a study: what each `<component>.<variable>` takes.

- a fixed value: every trial sets it;
- `values = [...]`: a list (a sweep takes each; the tuner chooses among them);
- `low`, `high` (with `log = true` for a log scale, `step` for a grid or a quantised range, `steps = N`
  for N points of a sweep, evenly or log spaced, ends included): a range. A sweep needs `steps` or `step`;
  the tuner samples the range (Optuna's FloatDistribution, IntDistribution for Integers).
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass
from typing import Union

import numpy as np

Value = Union[float, int, bool, str]


@dataclass(frozen=True)
class Fixed:
    value: Value

    def points(self) -> list[Value]:
        return [self.value]


@dataclass(frozen=True)
class Choice:
    values: tuple[Value, ...]

    def points(self) -> list[Value]:
        return list(self.values)


@dataclass(frozen=True)
class Range:
    low: float
    high: float
    log: bool = False
    step: float | None = None
    steps: int | None = None
    integer: bool = False

    def points(self) -> list[Value]:
        """The sweep's grid: `steps` points from low to high (log spaced with `log`), or every `step`."""
        if self.steps is not None:
            if self.steps == 1:
                grid = np.array([self.low])
            elif self.log:
                grid = np.geomspace(self.low, self.high, self.steps)
            else:
                grid = np.linspace(self.low, self.high, self.steps)
        else:
            count = int(math.floor((self.high - self.low) / self.step + 1e-9)) + 1
            grid = self.low + self.step * np.arange(count)
        values = [round_grid(float(v)) for v in grid]
        return [int(round(v)) for v in values] if self.integer else values

    def distribution(self):
        import optuna

        if self.integer:
            return optuna.distributions.IntDistribution(int(self.low), int(self.high), log=self.log,
                                                        step=int(self.step or 1))
        return optuna.distributions.FloatDistribution(self.low, self.high, log=self.log, step=self.step)


Space = Union[Fixed, Choice, Range]


def round_grid(value: float) -> float:
    """A grid point as the decimal it stands for (0.1 + 2 * 0.05 is 0.2, not 0.20000000000000004):
    parameters such as the kick's durations must be whole 10 ms cycles, and a study file's reader
    compares its values with the decimals written."""
    return float(f"{value:.12g}")


def sweep_points(spaces: dict[str, Space]) -> list[dict[str, Value]]:
    """Every combination of the spaces' points (the first parameter varies slowest)."""
    names = list(spaces)
    return [dict(zip(names, combination)) for combination in itertools.product(*(spaces[n].points() for n in names))]


def distributions(spaces: dict[str, Space]) -> dict[str, object]:
    """Optuna's distribution of every parameter the tuner chooses (not the fixed ones)."""
    import optuna

    out = {}
    for name, space in spaces.items():
        if isinstance(space, Range):
            out[name] = space.distribution()
        elif isinstance(space, Choice):
            out[name] = optuna.distributions.CategoricalDistribution(list(space.values))
    return out


def fixed_values(spaces: dict[str, Space]) -> dict[str, Value]:
    return {name: space.value for name, space in spaces.items() if isinstance(space, Fixed)}
