"""The balance controller's gains, designed with python-control: a Kalman filter and an LQR on the LIPM.

    python -m fmus.balance_controller.design                          # the defaults' design
    python -m fmus.balance_controller.design --measurement-noise 0.001 --json gains.json

- Estimator: the LIPM x'' = omega^2 (x - p) (THESIS.md 3.2, 3.3) of the CoM x (support-ankle frame)
  with the CoP p as its input, discretised with a zero-order hold at the 10 ms step (`control.c2d`);
  the stationary Kalman filter in predictor form (`control.dlqe`) estimates (x, x') from the
  kinematic CoM (the torque model's com.x), the process noise an unmodelled acceleration held over
  the step (pushes, the kicking leg), the measured CoP driving the model.
- Capture-point feedback: the capture point xi = x + x'/omega obeys xi' = omega (xi - p); the
  ankle moves the CoP by kappa = k_servo / (m g) metres per radian of its target offset a
  (a' = u). Discretised the same way, the LQR (`control.dlqr`) gives u = -K (xi, a).

The FMU does not import this module (nor python-control: imported into the interpreter that a host
which is not Python starts, it made that interpreter's finalisation crash, SIGSEGV in
Py_FinalizeEx, 4 of 12 runs of the C host of tests/fmu_build): its parameters are the gains this
design gives (parameters.py, whose defaults are the design of DESIGN_WEIGHTS; a test keeps them
equal). For other weights run this module and pass its gains as the FMU's parameters
(`naokick run -p balance_controller.<name>=<value>`, which it prints).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
from dataclasses import dataclass
from pathlib import Path

import control
import numpy as np

from . import lipm
from .parameters import COP_PER_RAD, DESIGN_WEIGHTS, STEP

# the weights' ranges: those of the parameters they replaced
RANGES = {"com_height": ("m", 0.1, 0.5), "process_noise": ("m/s2", 1e-3, 100.0),
          "measurement_noise": ("m", 1e-5, 0.1), "weight_capture": ("1/m2", 0.0, 1e6),
          "weight_offset": ("1/rad2", 1e-9, 1e6), "weight_rate": ("s2/rad2", 1e-9, 1e6)}


@dataclass(frozen=True)
class Weights:
    """What the design is made from (defaults: parameters.DESIGN_WEIGHTS)."""

    com_height: float = DESIGN_WEIGHTS["com_height"]
    process_noise: float = DESIGN_WEIGHTS["process_noise"]
    measurement_noise: float = DESIGN_WEIGHTS["measurement_noise"]
    weight_capture: float = DESIGN_WEIGHTS["weight_capture"]
    weight_offset: float = DESIGN_WEIGHTS["weight_offset"]
    weight_rate: float = DESIGN_WEIGHTS["weight_rate"]

    def __post_init__(self) -> None:
        for name, (unit, low, high) in RANGES.items():
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not low <= value <= high:
                raise ValueError(f"balance_controller design: weight {name} = {value!r} {unit} is not within "
                                 f"[{low!r}, {high!r}]")


@dataclass(frozen=True)
class Design:
    omega: float                    # 1/s
    lipm: control.StateSpace        # discrete LIPM (x, x'), inputs (p, acceleration)
    regulator: control.StateSpace   # discrete (xi, a), input a'
    L: np.ndarray                   # (2, 1) Kalman gain (predictor form), on the com.x residual
    K: np.ndarray                   # (1, 2) LQR gain on (xi excess, ankle offset): a' = -K @ (xi_e, a)
    estimator_poles: np.ndarray
    regulator_poles: np.ndarray
    estimator_covariance: np.ndarray   # P of dlqe's Riccati equation
    regulator_cost: np.ndarray         # S of dlqr's
    weights: Weights

    def parameters(self) -> dict[str, float]:
        """The balance controller's parameters this design gives (parameters.py's names)."""
        return {"omega": self.omega, "kalman_gain_position": float(self.L[0, 0]),
                "kalman_gain_velocity": float(self.L[1, 0]), "lqr_gain_capture": float(self.K[0, 0]),
                "lqr_gain_offset": float(self.K[0, 1])}


def design(weights: Weights = Weights(), step: float = STEP) -> Design:
    w = lipm.omega(weights.com_height)
    # x'' = w^2 x - w^2 p + acc: the CoP p is the model's input, the acceleration the process noise's
    pendulum = control.ss([[0.0, 1.0], [w * w, 0.0]], [[0.0, 0.0], [-w * w, 1.0]], [[1.0, 0.0]], [[0.0, 0.0]])
    discrete = control.c2d(pendulum, step, method="zoh")
    L, P, estimator_poles = control.dlqe(discrete.A, discrete.B[:, 1:], discrete.C,
                                         [[weights.process_noise ** 2]], [[weights.measurement_noise ** 2]],
                                         method="scipy")
    # xi' = w (xi - kappa a), a' = u
    capture = control.ss([[w, -w * COP_PER_RAD], [0.0, 0.0]], [[0.0], [1.0]], np.eye(2), np.zeros((2, 1)))
    regulator = control.c2d(capture, step, method="zoh")
    K, S, regulator_poles = control.dlqr(regulator.A, regulator.B,
                                         np.diag([weights.weight_capture, weights.weight_offset]),
                                         [[weights.weight_rate]], method="scipy")
    return Design(w, discrete, regulator, np.asarray(L), np.asarray(K), np.asarray(estimator_poles),
                  np.asarray(regulator_poles), np.asarray(P), np.asarray(S), weights)


UNITS = {"omega": "1/s", "kalman_gain_position": "1", "kalman_gain_velocity": "1/s",
         "lqr_gain_capture": "rad/(m.s)", "lqr_gain_offset": "1/s"}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m fmus.balance_controller.design",
                                     description="The balance controller's gains for a weighting (python-control).")
    for f in dataclasses.fields(Weights):
        unit = RANGES[f.name][0]
        parser.add_argument("--" + f.name.replace("_", "-"), type=float, default=f.default,
                            help=f"{unit} (default {f.default!r})")
    parser.add_argument("--json", type=Path, help="also write the gains {parameter: value} to this file")
    args = parser.parse_args(argv)
    try:
        d = design(Weights(**{f.name: getattr(args, f.name) for f in dataclasses.fields(Weights)}))
    except ValueError as error:
        parser.error(str(error))
    gains = d.parameters()
    print("weights: " + ", ".join(f"{k} = {v!r} {RANGES[k][0]}" for k, v in dataclasses.asdict(d.weights).items()))
    for name, value in gains.items():
        print(f"{name} = {value!r}  # {UNITS[name]}")
    print(f"estimator poles |z| = {', '.join(f'{abs(z):.4f}' for z in d.estimator_poles)}; "
          f"regulator poles |z| = {', '.join(f'{abs(z):.4f}' for z in d.regulator_poles)}")
    print("naokick run --variant balance " + " ".join(f"-p balance_controller.{k}={v!r}" for k, v in gains.items()))
    if args.json:
        args.json.write_text(json.dumps(gains, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
