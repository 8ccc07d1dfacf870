"""The balance controller's gains, designed with python-control on the linear inverted pendulum.

- Estimator: the LIPM x'' = omega^2 (x - p) (THESIS.md 3.2, 3.3) of the CoM x (support-ankle frame)
  with the CoP p as its input, discretised with a zero-order hold at the 10 ms step
  (`control.c2d`); a stationary Kalman filter (`control.dlqe`) estimates (x, x') from the
  kinematic CoM (the torque model's com.x), the measured CoP driving the model.
- Capture-point feedback: the capture point xi = x + x'/omega obeys xi' = omega (xi - p); the
  ankle moves the CoP by kappa = k_servo / (m g) metres per radian of its target offset a
  (a' = u). On this model (state: xi beyond its band, a) `control.dlqr` gives u = -K (xi, a).
"""

from __future__ import annotations

from dataclasses import dataclass

import control
import numpy as np

from . import lipm


@dataclass(frozen=True)
class Gains:
    omega: float                  # 1/s
    A: np.ndarray                 # discrete LIPM (x, x'), input p
    B: np.ndarray
    L: np.ndarray                 # Kalman gain (predictor form), on the com.x residual
    K: np.ndarray                 # LQR gain on (xi excess, ankle offset): a' = -K @ (xi_e, a)
    estimator_poles: np.ndarray
    regulator_poles: np.ndarray


def lipm_discrete(w: float, step: float) -> tuple[np.ndarray, np.ndarray]:
    """The LIPM (x, x') with the CoP as input, zero-order hold over `step`."""
    continuous = control.ss([[0.0, 1.0], [w * w, 0.0]], [[0.0], [-w * w]], [[1.0, 0.0]], [[0.0]])
    discrete = control.c2d(continuous, step, method="zoh")
    return np.asarray(discrete.A), np.asarray(discrete.B)


def design(com_height: float, step: float, cop_per_rad: float, process_noise: float, measurement_noise: float,
           weight_capture: float, weight_offset: float, weight_rate: float) -> Gains:
    w = lipm.omega(com_height)
    A, B = lipm_discrete(w, step)
    # process noise enters as an unknown acceleration (pushes, the kicking leg's momentum)
    G = np.array([[0.5 * step * step], [step]])
    L, _, estimator_poles = control.dlqe(A, G, np.array([[1.0, 0.0]]), [[process_noise ** 2]],
                                         [[measurement_noise ** 2]])
    # capture point xi' = w (xi - p), p = kappa a; a' = u
    regulator = control.c2d(control.ss([[w, -w * cop_per_rad], [0.0, 0.0]], [[0.0], [1.0]], np.eye(2),
                                       np.zeros((2, 1))), step, method="zoh")
    K, _, regulator_poles = control.dlqr(regulator.A, regulator.B, np.diag([weight_capture, weight_offset]),
                                         [[weight_rate]])
    return Gains(w, A, B, np.asarray(L), np.asarray(K), np.asarray(estimator_poles), np.asarray(regulator_poles))
