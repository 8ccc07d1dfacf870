"""The controller's gains (python-control) against independent closed forms and scipy's Riccati solvers."""

import math

import numpy as np
import pytest
from scipy.linalg import expm, solve_discrete_are

from fmus.balance_controller.design import design, lipm_discrete
from fmus.balance_controller.parameters import BalanceParameters
from fmus.balance_controller.core import COP_PER_RAD

H = 0.01


def test_the_discrete_lipm_is_its_closed_form():
    w = 6.1
    A, B = lipm_discrete(w, H)
    c, s = math.cosh(w * H), math.sinh(w * H)
    np.testing.assert_allclose(A, [[c, s / w], [w * s, c]], rtol=1e-12)
    np.testing.assert_allclose(B, [[1.0 - c], [-w * s]], rtol=1e-10)


def gains(p=BalanceParameters()):
    return design(p.com_height, H, COP_PER_RAD, p.process_noise, p.measurement_noise, p.weight_capture,
                  p.weight_offset, p.weight_rate)


def test_the_kalman_gain_solves_the_estimators_riccati_equation():
    p, g = BalanceParameters(), gains()
    C = np.array([[1.0, 0.0]])
    G = np.array([[0.5 * H * H], [H]])
    P = solve_discrete_are(g.A.T, C.T, G @ G.T * p.process_noise ** 2, np.array([[p.measurement_noise ** 2]]))
    L = g.A @ P @ C.T @ np.linalg.inv(C @ P @ C.T + p.measurement_noise ** 2)
    np.testing.assert_allclose(g.L, L, rtol=1e-8)
    assert np.all(np.abs(np.linalg.eigvals(g.A - g.L @ C)) < 1.0)


def test_the_lqr_gain_solves_the_regulators_riccati_equation_and_stabilises_it():
    p, g = BalanceParameters(), gains()
    w = g.omega
    Ac = np.array([[w, -w * COP_PER_RAD], [0.0, 0.0]])
    Bc = np.array([[0.0], [1.0]])
    M = expm(np.block([[Ac, Bc], [np.zeros((1, 3))]]) * H)        # zero-order hold
    A, B = M[:2, :2], M[:2, 2:]
    Q, R = np.diag([p.weight_capture, p.weight_offset]), np.array([[p.weight_rate]])
    P = solve_discrete_are(A, B, Q, R)
    K = np.linalg.solve(R + B.T @ P @ B, B.T @ P @ A)
    np.testing.assert_allclose(g.K, K, rtol=1e-6)
    assert np.all(np.abs(np.linalg.eigvals(A - B @ K)) < 1.0)
    assert g.K[0, 0] < 0 < g.K[0, 1]     # a capture point ahead raises the ankle target; the offset returns
