"""Parameters of the torque/ZMP estimator, each with unit, description and range.

The FMU wrapper declares one FMI parameter per field from this metadata; the README's
table lists them.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field

from ..nao_description import aldebaran
from .filters import TAU_MEANINGS, smoothing_coefficient
from .rigid_body import BASE_MOTIONS

CYCLE = 0.01     # s, the thesis' cycle (5.1.6)
MODELS = ("printed", "corrected")   # the thesis' model as printed, or with its four slips fixed (README.md)


def _p(default, unit, description, lo=None, hi=None, choices=None):
    return field(default=default, metadata={"unit": unit, "description": description, "min": lo, "max": hi,
                                            "choices": choices})


@dataclass(frozen=True)
class TorqueModelParameters:
    cycle: float = _p(CYCLE, "s", "Sampling cycle of the difference quotients (5.1.6: 10 ms); the FMU's "
                      "communication step", 1e-4, 0.1)
    model: str = _p("printed", None, "The thesis model: 'printed' (eqs. 4.18-4.31 as the thesis prints them) or "
                    "'corrected' (sin(gamma) in 4.20, the Steiner terms of 4.18, 4.25, 4.28, 4.29, the sign of 4.31's "
                    "x_dd z term)", choices=MODELS)
    tau_body: float = _p(0.65, "1", "Low-pass tau of the body moment M.body (5.1.8: 0.65); a smoothing factor "
                         "in [0, 1), or seconds if tau_meaning = 'time_constant'", 0.0, 100.0)
    tau_dalembert: float = _p(0.55, "1", "Low-pass tau of the d'Alembert moments M.arm_l, M.arm_r, M.leg "
                              "(5.1.8: 0.55); reading as tau_body", 0.0, 100.0)
    tau_meaning: str = _p("smoothing_factor", None, "Reading of the thesis' tau: 'smoothing_factor' "
                          "y_k = tau y_(k-1) + (1 - tau) x_k, or 'time_constant' (s, a = exp(-cycle/tau))",
                          choices=TAU_MEANINGS)
    m_nao: float = _p(aldebaran.TOTAL_MASS_THESIS, "kg", "Whole-robot mass of eqs. 4.31, 5.1, 6.2 (5.08 kg)",
                      0.1, 100.0)
    m_without_foot: float = _p(aldebaran.MASS_WITHOUT_FOOT, "kg", "Robot less one foot and ankle, eq. 4.32 "
                               "(4.78 kg)", 0.1, 100.0)
    cart_table_cutoff: float = _p(4.0, "Hz", "Cut-off of the second-order Butterworth low-pass on the "
                                  "cart-table CoM acceleration (eq. 3.1)", 0.1, 49.0)
    encoder_resolution: float = _p(math.radians(0.1), "rad", "Encoder resolution: the rigid-body joint "
                                   "tracker's measurement noise is resolution^2 / 12 (thesis 2.1.1: 0.1 deg)",
                                   1e-6, 0.1)
    rigid_body_jerk_psd: float = _p(100.0, "rad2/s5", "Rigid-body joint tracker: spectral density of the "
                                    "white jerk (larger: less lag, more noise)", 1e-3, 1e9)
    rigid_body_base: str = _p("complementary", None, "Rigid-body base acceleration: 'complementary' "
                              "(x, z: kinematic below the crossover, accelerometer above; y: accelerometer; "
                              "gyro), 'imu' or 'kinematic' (flat-foot constraint)", choices=BASE_MOTIONS)
    rigid_body_crossover: float = _p(3.0, "Hz", "Crossover of the complementary base acceleration", 0.1, 49.0)
    rigid_body_clamp: bool = _p(True, None, "Clamp the rigid-body ZMP into the support polygon (a CoP cannot "
                                "leave it)")
    contact_height: float = _p(0.005, "m", "A right-foot FSR point below this height (forward kinematics, "
                               "left sole on the floor) counts as touching: the polygon then spans both feet",
                               0.0, 0.1)

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            value = getattr(self, f.name)
            meta = f.metadata
            if meta["choices"] is not None:
                if value not in meta["choices"]:
                    raise ValueError(f"torque_model parameter {f.name} = {value!r} is not one of "
                                     f"{list(meta['choices'])}")
                continue
            if f.type in (bool, "bool"):
                if not isinstance(value, bool):
                    raise ValueError(f"torque_model parameter {f.name} = {value!r} must be a bool")
                continue
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
                raise ValueError(f"torque_model parameter {f.name} = {value!r} is not a finite number")
            if value < meta["min"] or value > meta["max"]:
                unit = f" {meta['unit']}" if meta["unit"] else ""
                raise ValueError(f"torque_model parameter {f.name} = {value!r} is outside "
                                 f"[{meta['min']}, {meta['max']}]{unit}")
        nyquist = 0.5 / self.cycle
        for name in ("cart_table_cutoff", "rigid_body_crossover"):
            if getattr(self, name) >= nyquist:
                raise ValueError(f"torque_model parameter {name} = {getattr(self, name)!r} Hz must be below "
                                 f"the Nyquist frequency {nyquist} Hz of cycle = {self.cycle} s")
        for name in ("tau_body", "tau_dalembert"):
            try:
                smoothing_coefficient(getattr(self, name), self.tau_meaning, self.cycle)
            except ValueError as error:
                raise ValueError(f"torque_model parameter {name}: {error}") from None
        if self.m_without_foot > self.m_nao:
            raise ValueError(f"torque_model parameter m_without_foot = {self.m_without_foot!r} kg exceeds "
                             f"m_nao = {self.m_nao!r} kg")


def parameter_fields() -> tuple[dataclasses.Field, ...]:
    return dataclasses.fields(TorqueModelParameters)
