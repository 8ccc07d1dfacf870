"""The affine core (core protocol of CONTRIBUTING.md): y(k+1) = a*y(k) + b*u(k) + c.

Small enough that a test computes every expected value by hand. It also passes an
Integer and a Boolean through, and fails on purpose at a chosen time.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from ..fmu_runtime.state_fields import StateReader, plain

STEP = 0.01


@dataclass(frozen=True)
class AffineParameters:
    a: float = 1.0
    b: float = 0.0
    c: float = 0.0
    y0: float = 0.0
    fail_at: float = -1.0      # s: the step that starts at this time fails; < 0: never


class Affine:
    def __init__(self, parameters: AffineParameters) -> None:
        for name in ("a", "b", "c", "y0", "fail_at"):
            value = getattr(parameters, name)
            if not math.isfinite(value):
                raise ValueError(f"parameter {name} = {value} is not a finite number")
        self.parameters = parameters
        self.y = parameters.y0
        self.count = 0
        self.level = 0
        self.flag = False

    @property
    def time(self) -> float:
        return self.count * STEP

    def outputs(self) -> dict:
        return {"y": self.y, "count": self.count, "positive": self.y > 0, "level_out": self.level,
                "flag_out": self.flag}

    def step(self, inputs: dict) -> None:
        p = self.parameters
        if p.fail_at >= 0 and self.time >= p.fail_at - 1e-9:
            # a failed step, like unstable physics: a RuntimeError (CONTRIBUTING.md)
            raise RuntimeError(f"failing on purpose at t = {self.time:.2f} s (fail_at = {p.fail_at} s)")
        self.y = p.a * self.y + p.b * inputs["u"] + p.c
        self.level = inputs["level"]
        self.flag = inputs["flag"]
        self.count += 1

    def get_state(self) -> dict:
        return {"parameters": plain(self.parameters), "y": self.y, "count": self.count, "level": self.level,
                "flag": self.flag}

    def set_state(self, state: dict) -> None:
        fields = StateReader(state, "affine", ("parameters", "y", "count", "level", "flag"))
        fields.same("parameters", plain(self.parameters))
        values = fields.real("y"), fields.integer("count", low=0), fields.integer("level"), fields.boolean("flag")
        self.y, self.count, self.level, self.flag = values
