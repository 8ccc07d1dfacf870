"""Wrapper of the affine test core, built like the project's FMUs."""

from pathlib import Path

from ..fmu_runtime.errors import ParameterError, StepError
from ..fmu_runtime.slave import ContractSlave
from .core import Affine, AffineParameters


class AffineSlave(ContractSlave):
    model_identifier = "affine"
    description = "Test FMU: y(k+1) = a*y(k) + b*u(k) + c; passes level and flag through."

    def __init__(self, **kwargs) -> None:
        super().__init__(**kwargs)
        self.u, self.level, self.flag = 0.0, 0, False
        self.params = {name: getattr(AffineParameters(), name) for name in ("a", "b", "c", "y0", "fail_at")}
        self.label, self.trace_path = "", ""
        self.add_real("u", "input", "Input signal", unit="m", start=0.0, min=-1e6, max=1e6,
                      getter=lambda: self.u, setter=lambda v: setattr(self, "u", v))
        self.add_integer("level", "input", "Integer passed through", start=0,
                         getter=lambda: self.level, setter=lambda v: setattr(self, "level", v))
        self.add_boolean("flag", "input", "Boolean passed through", start=False,
                         getter=lambda: self.flag, setter=lambda v: setattr(self, "flag", v))
        for name, unit in (("a", "1"), ("b", "1"), ("c", "m"), ("y0", "m"), ("fail_at", "s")):
            self.add_real(name, "parameter", f"Parameter {name}", unit=unit, start=self.params[name],
                          getter=lambda n=name: self.params[n],
                          setter=lambda v, n=name: self.params.__setitem__(n, v))
        self.add_string("label", "parameter", "Written to trace_path at terminate", start="",
                        getter=lambda: self.label, setter=lambda v: setattr(self, "label", v))
        self.add_string("trace_path", "parameter", "File written at terminate (empty: none)", start="",
                        getter=lambda: self.trace_path, setter=lambda v: setattr(self, "trace_path", v))
        self.add_real("y", "output", "a*y + b*u + c after the step", unit="m", getter=lambda: self.core.y)
        self.add_integer("count", "output", "Steps taken", getter=lambda: self.core.count)
        self.add_boolean("positive", "output", "y > 0", getter=lambda: self.core.y > 0)
        self.add_integer("level_out", "output", "level at the last step", getter=lambda: self.core.level)
        self.add_boolean("flag_out", "output", "flag at the last step", getter=lambda: self.core.flag)

    def build_core(self) -> Affine:
        try:
            return Affine(AffineParameters(**self.params))
        except ValueError as error:
            raise ParameterError(f"{self._who()}: {error}") from None

    def step(self, current_time: float, step_size: float) -> None:
        try:
            self.core.step({"u": self.u, "level": self.level, "flag": self.flag})
        except (ValueError, RuntimeError) as error:
            raise StepError(f"{self._who()}: {error}") from None

    def on_terminate(self) -> None:
        if self.trace_path:
            Path(self.trace_path).write_text(f"{self.label} {self.core.count}\n")
