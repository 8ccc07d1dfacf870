"""FMU wrapper of the pass-through arm command: declarations and delegation to core.ArmPassThrough."""

from ..fmu_runtime.errors import InputError
from ..fmu_runtime.slave import ContractSlave
from ..nao_description import signal_ranges
from .core import ARM_LIMITS, STAND_ARM, ArmPassThrough


class ArmPassThroughSlave(ContractSlave):
    model_identifier = "arm_passthrough"
    description = ("Pass-through in place of the PID arm balancer: arm_cmd = u_ff (the kick generator's "
                   "feed-forward); zmp and enable are accepted and unused.")
    bundle = ("nao_description",)

    def __init__(self, **kwargs) -> None:
        super().__init__(**kwargs)

        def outputs():                 # the outputs' one container: a get of several is one call
            return self.core.outputs()

        self.zmp, self.enable, self.u_ff = 0.0, False, STAND_ARM
        low, high = signal_ranges.zmp_range()
        self.add_real("zmp", "input", "ZMP x in the support-ankle frame (unused; the PID's connector and range)",
                      unit="m", start=0.0, min=low, max=high, getter=lambda: self.zmp,
                      setter=lambda v: setattr(self, "zmp", v))
        self.add_boolean("enable", "input", "Control window (unused; the PID's connector)", start=False,
                         getter=lambda: self.enable, setter=lambda v: setattr(self, "enable", v))
        self.add_real("u_ff", "input", "Feed-forward support-arm ShoulderPitch", unit="rad", start=STAND_ARM,
                      min=ARM_LIMITS[0], max=ARM_LIMITS[1],
                      getter=lambda: self.u_ff, setter=lambda v: setattr(self, "u_ff", v))
        self.add_real("arm_cmd", "output", "Support-arm ShoulderPitch target = u_ff of the step before", unit="rad",
                      min=ARM_LIMITS[0], max=ARM_LIMITS[1], source=(outputs, "arm_cmd"))
        self.add_real("u", "output", "Deflection from u_ff: always 0", unit="rad",
                      source=(outputs, "u"))

    def build_core(self) -> ArmPassThrough:
        try:
            return ArmPassThrough(u_ff=self.u_ff)
        except ValueError as error:
            raise InputError(f"{self._who()}: {error}") from None

    def step(self, current_time: float, step_size: float) -> None:
        try:
            self.core.step({"zmp": self.zmp, "enable": self.enable, "u_ff": self.u_ff})
        except ValueError as error:
            raise InputError(f"{self._who()}: {error}") from None

    def step_checkpoint(self):
        return self.core.checkpoint()

    def step_rollback(self, checkpoint) -> None:
        self.core.rollback(checkpoint)

    def output_values(self) -> list:
        outputs = self.core.outputs()
        return [outputs["arm_cmd"], outputs["u"]]
