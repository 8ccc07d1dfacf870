"""FMU wrapper of the torque/ZMP estimator: declarations and delegation only (the model is in core.py)."""

from ..fmu_runtime.errors import InputError, ParameterError, StepError
from ..fmu_runtime.slave import ContractSlave
from ..nao_description import signal_ranges as ranges
from .core import FSR_INPUTS, IMU_INPUTS, JOINT_INPUTS, OUTPUT_NAMES, TorqueModel, start_inputs
from .parameters import TorqueModelParameters, parameter_fields

IMU_TEXT = {"acc": ("m/s2", "Torso accelerometer, specific force along the torso's {} axis (at most 16 g)"),
            "gyro": ("rad/s", "Torso gyroscope, angular velocity about the torso's {} axis (at most 2000 deg/s)")}
IMU_RANGE = {"acc": ranges.acc_range(), "gyro": ranges.gyro_range()}
ZMP_TEXT = ", within +-{:g} m (beyond: the step is refused)".format(ranges.ZMP_ESTIMATE_LIMIT)
FSR_TEXT = {"FL": "front left", "FR": "front right", "RL": "rear left", "RR": "rear right"}
OUTPUT_TEXT = {
    "M.arm_l": ("N.m", "Left-arm d'Alembert moment about the support ankle's y axis, eq. 4.20, low-passed"),
    "M.arm_r": ("N.m", "Right-arm d'Alembert moment, eq. 4.20, low-passed"),
    "M.leg": ("N.m", "Kicking (right) leg d'Alembert moment, eq. 4.30, low-passed"),
    "M.body": ("N.m", "Body moment from the accelerometer, eq. 4.31, low-passed"),
    "M.static": ("N.m", "Static moment -x_com m g, eq. 4.32"),
    "M.total": ("N.m", "Sum of the five moments (section 4.5)"),
    "zmp.model": ("m", "ZMP x of the thesis' model, -M.total / (m_nao g), eq. 5.1, ankle frame"),
    "zmp.cart_table": ("m", "Cart-table ZMP x, eq. 3.1, ankle frame"),
    "zmp.fsr": ("m", "FSR reference ZMP x of the left foot, eqs. 6.1-6.2, ankle frame"),
    "zmp.rigid_body": ("m", "ZMP x from the multibody dynamics (Pinocchio RNEA, IMU), ankle frame"),
    "zmp.rigid_body_y": ("m", "ZMP y from the multibody dynamics, ankle frame"),
    "com.x": ("m", "Whole-body CoM x in the ankle frame from the measured angles"),
    "com.z": ("m", "Whole-body CoM z in the ankle frame from the measured angles"),
}


class TorqueModelSlave(ContractSlave):
    model_identifier = "torque_model"
    description = ("The thesis' robot-specific dynamic model of the NAO's support-ankle moment (arms, kicking "
                   "leg, body, static) with its ZMP, the cart-table and FSR reference ZMPs, and a rigid-body "
                   "ZMP from the full multibody dynamics, all from measured joint angles, IMU and FSRs.")
    bundle = ("nao_description",)
    requirements = ("numpy>=1.26,<3", "pin>=3.4,<5", "eigenpy>=3.1,<4")

    def __init__(self, **kwargs) -> None:
        super().__init__(**kwargs)

        def values():                 # the outputs' one container: a get of several is one call
            return self.values

        defaults = TorqueModelParameters()
        self.parameter_values = {f.name: getattr(defaults, f.name) for f in parameter_fields()}
        self.input_values = start_inputs()
        self.values = {name: 0.0 for name in OUTPUT_NAMES}
        self.add_parameters(parameter_fields(), "parameter_values")
        for name in JOINT_INPUTS:
            self._add_input(name, "rad", f"Measured angle of {name[2:]} (encoder), within its joint range widened "
                            f"by {ranges.ENCODER_MARGIN} rad", ranges.encoder_range(name[2:]))
        for name in IMU_INPUTS:
            kind, axis = name.split(".")
            unit, text = IMU_TEXT[kind]
            self._add_input(name, unit, text.format(axis), IMU_RANGE[kind])
        for name in FSR_INPUTS:
            _, side, sensor = name.split(".")
            foot = "left" if side == "L" else "right"
            self._add_input(name, "kg", f"FSR {FSR_TEXT[sensor]} of the {foot} foot, as NAOqi reports it (kg; "
                            "25 N saturating, with offset and noise)", ranges.fsr_range())
        for name in OUTPUT_NAMES:
            unit, text = OUTPUT_TEXT[name]
            zmp = name.startswith("zmp.")
            com = name.startswith("com.")
            low, high = ranges.zmp_range() if zmp else (ranges.com_range() if com else (None, None))
            extra = ZMP_TEXT if zmp else (f", within +-{ranges.COM_LIMIT:g} m" if com else "")
            self.add_real(name, "output", text + extra, unit=unit, min=low, max=high,
                          source=(values, name))

    def _add_input(self, name: str, unit: str, description: str, limits: tuple[float, float]) -> None:
        self.add_real(name, "input", description, unit=unit, start=self.input_values[name], min=limits[0],
                      max=limits[1], store=self.input_values)

    def build_core(self) -> TorqueModel:
        try:
            return TorqueModel(TorqueModelParameters(**self.parameter_values), self.bundled_package_dir("nao_description"))
        except ValueError as error:
            raise ParameterError(self.core_message(error)) from None

    def configure(self) -> None:
        super().configure()
        self.values = self.core.outputs()

    def after_restore(self) -> None:
        self.values = self.core.outputs()

    def check_step(self, current_time: float, step_size: float) -> None:
        if not self._configured:
            self._configure_now()
        cycle = self.core.parameters.cycle
        if not (step_size > 0 and abs(step_size - cycle) <= 1e-9 * cycle):
            raise StepError(f"{self._who()}: fmi2DoStep: takes communication steps of cycle = {cycle} s only (its "
                            f"difference quotients are per cycle), got {step_size!r} s at t = {current_time} s")

    def step(self, current_time: float, step_size: float) -> None:
        try:
            self.core.step(self.input_values)
        except ValueError as error:
            raise InputError(self.core_message(error)) from None
        self.values = self.core.outputs()

    def time_quantum(self) -> float:
        return self.core.parameters.cycle

    def step_checkpoint(self):
        return self.core.checkpoint(), self.values

    def step_rollback(self, checkpoint) -> None:
        core, self.values = checkpoint
        self.core.rollback(core)

    def output_values(self) -> list:
        values = self.values
        return [values[name] for name in OUTPUT_NAMES]

