"""The balance controller's gains: a Kalman filter and an LQR on the linear inverted pendulum.

- Estimator: the LIPM x'' = omega^2 (x - p) (THESIS.md 3.2, 3.3) of the CoM x (support-ankle frame)
  with the CoP p as its input, discretised with a zero-order hold at the 10 ms step; the
  stationary Kalman filter (predictor form) estimates (x, x') from the kinematic CoM (the torque
  model's com.x), the measured CoP driving the model.
- Capture-point feedback: the capture point xi = x + x'/omega obeys xi' = omega (xi - p); the
  ankle moves the CoP by kappa = k_servo / (m g) metres per radian of its target offset a
  (a' = u). On this model the discrete LQR gives u = -K (xi, a).

This is python-control's design (`control.c2d(..., "zoh")`, `control.dlqe`, `control.dlqr`;
tests/balance_controller/test_design.py asserts the gains equal python-control's). The core
computes it with numpy alone: importing python-control (it imports matplotlib and scipy.signal)
into the interpreter that a host which is not Python starts made that interpreter's finalisation
crash (SIGSEGV in Py_FinalizeEx, 4 of 12 runs of the C host of tests/fmu_build).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import lipm

RICCATI_TOLERANCE = 1e-14       # relative change of the Riccati iteration's solution at convergence
RICCATI_ITERATIONS = 100_000


@dataclass(frozen=True)
class Gains:
    omega: float                  # 1/s
    A: np.ndarray                 # discrete LIPM (x, x'), input p
    B: np.ndarray
    L: np.ndarray                 # Kalman gain (predictor form), on the com.x residual
    K: np.ndarray                 # LQR gain on (xi excess, ankle offset): a' = -K @ (xi_e, a)
    estimator_poles: np.ndarray
    regulator_poles: np.ndarray


def expm(matrix: np.ndarray) -> np.ndarray:
    """The matrix exponential: scaling and squaring of its Taylor series (small matrices)."""
    norm = np.linalg.norm(matrix, 1)
    squarings = max(0, int(np.ceil(np.log2(norm))) + 1) if norm > 0.5 else 0
    scaled = matrix / 2.0 ** squarings
    term = np.eye(len(matrix))
    total = term.copy()
    for k in range(1, 30):
        term = term @ scaled / k
        total = total + term
    for _ in range(squarings):
        total = total @ total
    return total


def zero_order_hold(A: np.ndarray, B: np.ndarray, step: float) -> tuple[np.ndarray, np.ndarray]:
    """(Ad, Bd) of x' = A x + B u with u held over `step` (python-control's c2d 'zoh')."""
    n, m = B.shape
    block = np.zeros((n + m, n + m))
    block[:n, :n], block[:n, n:] = A, B
    held = expm(block * step)
    return held[:n, :n], held[:n, n:]


def riccati(A: np.ndarray, B: np.ndarray, Q: np.ndarray, R: np.ndarray) -> np.ndarray:
    """The stabilising solution P of the discrete algebraic Riccati equation
    P = A'PA - A'PB (R + B'PB)^-1 B'PA + Q, by iterating it from Q until it no longer changes."""
    P = Q.copy()
    with np.errstate(over="ignore", invalid="ignore"):      # a diverging iteration ends as non-finite
        return _iterate(P, A, B, Q, R)


def _iterate(P, A, B, Q, R) -> np.ndarray:
    for _ in range(RICCATI_ITERATIONS):
        gain = np.linalg.solve(R + B.T @ P @ B, B.T @ P @ A)
        following = A.T @ P @ A - A.T @ P @ B @ gain + Q
        following = 0.5 * (following + following.T)
        if not np.isfinite(following).all():
            break
        if np.abs(following - P).max() <= RICCATI_TOLERANCE * max(1.0, np.abs(following).max()):
            return following
        P = following
    raise ValueError("balance_controller: the Riccati iteration does not converge (unstabilisable weights)")


def lipm_discrete(w: float, step: float) -> tuple[np.ndarray, np.ndarray]:
    """The LIPM (x, x') with the CoP as input, zero-order hold over `step`."""
    return zero_order_hold(np.array([[0.0, 1.0], [w * w, 0.0]]), np.array([[0.0], [-w * w]]), step)


def design(com_height: float, step: float, cop_per_rad: float, process_noise: float, measurement_noise: float,
           weight_capture: float, weight_offset: float, weight_rate: float) -> Gains:
    w = lipm.omega(com_height)
    A, B = lipm_discrete(w, step)
    C = np.array([[1.0, 0.0]])
    # Kalman (python-control's dlqe): the dual Riccati equation; process noise enters as an unknown
    # acceleration (pushes, the kicking leg's momentum)
    G = np.array([[0.5 * step * step], [step]])
    R_noise = np.array([[measurement_noise ** 2]])
    P = riccati(A.T, C.T, G @ G.T * process_noise ** 2, R_noise)
    L = A @ P @ C.T @ np.linalg.inv(C @ P @ C.T + R_noise)
    # capture point xi' = w (xi - p), p = kappa a; a' = u
    Ar, Br = zero_order_hold(np.array([[w, -w * cop_per_rad], [0.0, 0.0]]), np.array([[0.0], [1.0]]), step)
    R_rate = np.array([[weight_rate]])
    S = riccati(Ar, Br, np.diag([weight_capture, weight_offset]), R_rate)
    K = np.linalg.solve(R_rate + Br.T @ S @ Br, Br.T @ S @ Ar)
    return Gains(w, A, B, L, K, np.linalg.eigvals(A - L @ C), np.linalg.eigvals(Ar - Br @ K))
