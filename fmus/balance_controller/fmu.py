"""FMU wrapper of the balance controller: declarations and delegation to core.BalanceController."""

from dataclasses import asdict

from ..fmu_runtime.errors import InputError, ParameterError
from ..fmu_runtime.slave import ContractSlave
from ..nao_description import robot
from ..nao_description import signal_ranges as ranges
from .core import CONTROLLED, FSR, SUPPORT_PITCH, BalanceController
from .parameters import PARAMETER_SETS, BalanceParameters, parameter_fields


class BalanceControllerSlave(ContractSlave):
    model_identifier = "balance_controller"
    description = ("Balance for the kick on the left foot: a LIPM Kalman estimate of the capture point; the "
                   "support ankle yields to CoP peaks while it is safe and drives the CoP to the edge (LQR) when "
                   "it is not; targets of the support leg and the arms from the kick generator's.")
    bundle = ("nao_description",)
    requirements = ("numpy>=1.26,<3",)   # floor: pyproject.toml
    not_bundled = ("design.py",)         # the gains' design (python-control): a tool, the FMU takes its gains

    def __init__(self, **kwargs) -> None:
        super().__init__(**kwargs)

        def outputs():                 # the outputs' one container: a get of several is one call
            return self.core.outputs()

        self.parameters = asdict(PARAMETER_SETS["simulation"])
        self.add_parameters(parameter_fields(), "parameters")
        kick_ready = robot.keyframe_pose("kick-ready")
        self.inputs: dict = {f"q_ff.{j}": kick_ready[j] for j in CONTROLLED}
        self.inputs.update({"phase": 0, "control_enable": False, "com.x": 0.0, "com.z": 0.2, "gyro.y": 0.0,
                            "acc.x": 0.0, "acc.z": 9.81, **{name: 0.0 for name in FSR},
                            **{f"q.{j}": kick_ready[j] for j in SUPPORT_PITCH}})
        for j in CONTROLLED:
            low, high = robot.JOINT_LIMITS[j]
            self.add_real(f"q_ff.{j}", "input", f"The kick generator's {j} target", unit="rad",
                          start=kick_ready[j], min=low, max=high, **self._io(f"q_ff.{j}"))
        self.add_integer("phase", "input", "The kick generator's phase (0 stand ... 5 done)", start=0, min=0, max=5,
                         **self._io("phase"))
        self.add_boolean("control_enable", "input", "The kick generator's control window (the kick's 300 ms)",
                         start=False, **self._io("control_enable"))
        # the ranges of the plant's outputs (nao_description.signal_ranges): whatever it gives is taken
        for name, unit, text, (low, high) in (("gyro.y", "rad/s", "Torso gyroscope y", ranges.gyro_range()),
                                              ("acc.x", "m/s2", "Torso accelerometer x", ranges.acc_range()),
                                              ("acc.z", "m/s2", "Torso accelerometer z", ranges.acc_range())):
            self.add_real(name, "input", text, unit=unit, start=self.inputs[name], min=low, max=high,
                          **self._io(name))
        for j in SUPPORT_PITCH:
            low, high = ranges.encoder_range(j)
            self.add_real(f"q.{j}", "input", f"Encoder angle of {j}", unit="rad", start=kick_ready[j],
                          min=low, max=high, **self._io(f"q.{j}"))
        for name in FSR:
            self.add_real(name, "input", f"Foot pressure sensor {name[4:]} (NAOqi kg)", unit="kg", start=0.0,
                          min=ranges.fsr_range()[0], max=ranges.fsr_range()[1], **self._io(name))
        self.add_real("com.x", "input", "Kinematic CoM x in the support-ankle frame (the torque model's)", unit="m",
                      start=0.0, min=-ranges.COM_LIMIT, max=ranges.COM_LIMIT, **self._io("com.x"))
        self.add_real("com.z", "input", "Kinematic CoM z in the support-ankle frame (the torque model's)", unit="m",
                      start=0.2, min=-ranges.COM_LIMIT, max=ranges.COM_LIMIT, **self._io("com.z"))
        for j in CONTROLLED:
            low, high = robot.JOINT_LIMITS[j]
            self.add_real(f"q_ref.{j}", "output", f"{j} target: the feed-forward plus the balance offset, within "
                          "the joint limits", unit="rad", min=low, max=high,
                          source=(outputs, f"q_ref.{j}"))
        self.add_real("capture_point.x", "output", "Estimated capture point x (LIPM), support-ankle frame", unit="m",
                      source=(outputs, "capture_point.x"))
        self.add_real("cop.x", "output", "Left-foot CoP x from its FSRs, ankle frame", unit="m",
                      source=(outputs, "cop.x"))
        self.add_real("cop.y", "output", "Left-foot CoP y from its FSRs, ankle frame", unit="m",
                      source=(outputs, "cop.y"))
        self.add_real("foot_tilt", "output", "The support foot's pitch in the world (IMU less encoders; 0 without "
                      "tilt_correction)", unit="rad", source=(outputs, "foot_tilt"))
        self.add_boolean("single_support", "output", "Standing on the left foot in the kick (control acts)",
                         source=(outputs, "single_support"))

    def _io(self, name: str) -> dict:
        return {"getter": lambda: self.inputs[name], "setter": lambda v: self.inputs.__setitem__(name, v)}

    def build_core(self) -> BalanceController:
        try:
            parameters = BalanceParameters(**self.parameters)
        except ValueError as error:
            raise ParameterError(f"{self._who()}: {error}") from None
        try:
            return BalanceController(parameters, {f"q_ff.{j}": self.inputs[f"q_ff.{j}"] for j in CONTROLLED})
        except ValueError as error:
            raise InputError(f"{self._who()}: {error}") from None

    def step(self, current_time: float, step_size: float) -> None:
        try:
            self.core.step(dict(self.inputs))
        except ValueError as error:
            raise InputError(f"{self._who()}: {error}") from None
