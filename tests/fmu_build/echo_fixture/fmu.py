"""A tiny FMU for testing the build and runtime machinery: y = gain * u, n counts steps (u = 7: a bug
before the step, u = 8: a failure half-way through it)."""

from ..fmu_runtime.errors import ParameterError
from ..fmu_runtime.slave import ContractSlave
from ..fmu_runtime.state_fields import StateReader

BUILD_VARIANT = 1.0   # the tests rewrite this to build two different FMUs of one name


class EchoCore:
    def __init__(self, gain: float) -> None:
        self.gain = gain
        self.y = 0.0
        self.steps = 0

    def get_state(self) -> dict:
        return {"gain": self.gain, "y": self.y, "steps": self.steps}

    def set_state(self, state: dict) -> None:
        fields = StateReader(state, "echo", ("gain", "y", "steps"))
        fields.same("gain", self.gain)
        self.y, self.steps = fields.real("y"), fields.integer("steps", low=0)


class EchoSlave(ContractSlave):
    model_identifier = "echo"
    description = "Test FMU: y = gain * u."

    def __init__(self, **kwargs) -> None:
        super().__init__(**kwargs)
        self.u = 0.0
        self.gain = 2.0
        self.add_real("u", "input", "Input signal", unit="m", start=0.0, min=-10.0, max=10.0,
                      getter=lambda: self.u, setter=lambda v: setattr(self, "u", v))
        self.add_real("gain", "parameter", "Gain, >= 0", unit="1", start=2.0,
                      getter=lambda: self.gain, setter=lambda v: setattr(self, "gain", v))
        self.add_real("y", "output", "gain * u after the step", unit="m", getter=lambda: self.core.y)
        self.add_integer("steps", "output", "Steps taken", getter=lambda: self.core.steps)
        self.add_real("variant", "output", "Which build this is", getter=lambda: BUILD_VARIANT)

    def build_core(self) -> EchoCore:
        if self.gain < 0:
            raise ParameterError(f"{self._who()}: parameter gain = {self.gain} must be >= 0")
        return EchoCore(self.gain)

    def configure(self) -> None:
        super().configure()
        self.log_info(f"{self._who()}: configured, 100% ready")

    def step(self, current_time: float, step_size: float) -> None:
        if self.u == 7.0:
            raise ZeroDivisionError("a bug in the step")
        self.core.steps += 1
        if self.u == 8.0:
            raise RuntimeError("failed half-way")          # a core left half-updated
        self.core.y = self.core.gain * self.u
