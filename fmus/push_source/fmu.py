"""FMU wrapper of the push source: declarations and delegation to core.PushSource."""

from dataclasses import asdict

from ..fmu_runtime.errors import ParameterError
from ..fmu_runtime.slave import ContractSlave
from .core import FORCE_LIMIT, OUTPUTS, PUSH_FIELDS, PushParameters, PushSource


class PushSourceSlave(ContractSlave):
    model_identifier = "push_source"
    description = ("A rectangular force pulse (start time, duration, force x and y) for the plant's push inputs: "
                   "at each 10 ms step its mean force over the step, so the plant receives the pulse's impulse.")
    stop_time = 5.0

    def __init__(self, **kwargs) -> None:
        super().__init__(**kwargs)

        def values():                 # the outputs' one container: a get of several is one call
            return self.values

        self.parameters = asdict(PushParameters())
        self.values = {name: 0.0 for name in OUTPUTS}
        self.add_parameters(PUSH_FIELDS, "parameters")
        for name, axis in zip(OUTPUTS, "xy"):
            self.add_real(name, "output", f"Push force {axis}, world frame: the pulse's mean over the coming step",
                          unit="N", min=-FORCE_LIMIT, max=FORCE_LIMIT, source=(values, name))

    def build_core(self) -> PushSource:
        try:
            return PushSource(PushParameters(**self.parameters))
        except ValueError as error:
            raise ParameterError(f"{self._who()}: {error}") from None

    def configure(self) -> None:
        super().configure()
        self.values = self.core.outputs()

    def step(self, current_time: float, step_size: float) -> None:
        self.core.step({})
        self.values = self.core.outputs()

    def after_restore(self) -> None:
        self.values = self.core.outputs()
