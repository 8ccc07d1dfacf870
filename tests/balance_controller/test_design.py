"""The controller's gains against python-control's design (c2d, dlqe, dlqr) and closed forms."""

import math

import control
import numpy as np
import pytest

from fmus.balance_controller.core import COP_PER_RAD
from fmus.balance_controller.design import design, expm, lipm_discrete, riccati
from fmus.balance_controller.parameters import BalanceParameters

H = 0.01


def gains(p):
    return design(p.com_height, H, COP_PER_RAD, p.process_noise, p.measurement_noise, p.weight_capture,
                  p.weight_offset, p.weight_rate)


def test_the_discrete_lipm_is_its_closed_form_and_python_controls():
    w = 6.1
    A, B = lipm_discrete(w, H)
    c, s = math.cosh(w * H), math.sinh(w * H)
    np.testing.assert_allclose(A, [[c, s / w], [w * s, c]], rtol=1e-13)
    np.testing.assert_allclose(B, [[1.0 - c], [-w * s]], rtol=1e-10)
    reference = control.c2d(control.ss([[0, 1], [w * w, 0]], [[0], [-w * w]], [[1, 0]], [[0]]), H, method="zoh")
    np.testing.assert_allclose(A, reference.A, rtol=1e-12)
    np.testing.assert_allclose(B, reference.B, rtol=1e-10)


def test_expm_of_a_rotation_and_of_a_large_matrix():
    angle = 2.5
    np.testing.assert_allclose(expm(np.array([[0.0, -angle], [angle, 0.0]])),
                               [[math.cos(angle), -math.sin(angle)], [math.sin(angle), math.cos(angle)]], atol=1e-13)
    assert expm(np.array([[30.0]]))[0, 0] == pytest.approx(math.exp(30.0), rel=1e-12)


@pytest.mark.parametrize("p", [BalanceParameters(), BalanceParameters(process_noise=3.0, measurement_noise=0.002,
                                                                      weight_capture=10.0, weight_rate=0.01)])
def test_the_gains_are_python_controls(p):
    g = gains(p)
    C = np.array([[1.0, 0.0]])
    G = np.array([[0.5 * H * H], [H]])
    L, _, poles = control.dlqe(g.A, G, C, [[p.process_noise ** 2]], [[p.measurement_noise ** 2]])
    np.testing.assert_allclose(g.L, L, rtol=1e-8)
    np.testing.assert_allclose(sorted(np.abs(g.estimator_poles)), sorted(np.abs(poles)), rtol=1e-8)
    w = g.omega
    regulator = control.c2d(control.ss([[w, -w * COP_PER_RAD], [0.0, 0.0]], [[0.0], [1.0]], np.eye(2),
                                       np.zeros((2, 1))), H, method="zoh")
    K, _, poles = control.dlqr(regulator.A, regulator.B, np.diag([p.weight_capture, p.weight_offset]),
                               [[p.weight_rate]])
    np.testing.assert_allclose(g.K, K, rtol=1e-8)
    np.testing.assert_allclose(sorted(np.abs(g.regulator_poles)), sorted(np.abs(poles)), rtol=1e-8)
    assert np.all(np.abs(g.estimator_poles) < 1.0) and np.all(np.abs(g.regulator_poles) < 1.0)
    assert g.K[0, 0] < 0 < g.K[0, 1]     # a capture point ahead raises the ankle target; the offset returns


def test_an_unstabilisable_riccati_equation_is_refused():
    with pytest.raises(ValueError, match="the Riccati iteration does not converge"):
        riccati(np.array([[2.0]]), np.array([[0.0]]), np.array([[1.0]]), np.array([[1.0]]))
