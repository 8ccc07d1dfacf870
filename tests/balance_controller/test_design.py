"""The controller's gains: the defaults are python-control's design of the documented weights; the
design checked independently (closed-form discretisations, scipy's Riccati solver, the poles)."""

import dataclasses
import json
import math

import numpy as np
import pytest
from scipy.linalg import solve_discrete_are

from fmus.balance_controller import lipm
from fmus.balance_controller.design import Weights, design, main
from fmus.balance_controller.parameters import COP_PER_RAD, DESIGN_WEIGHTS, PARAMETER_SETS, BalanceParameters
from fmus.nao_description import aldebaran

H = 0.01
GAINS = ("omega", "kalman_gain_position", "kalman_gain_velocity", "lqr_gain_capture", "lqr_gain_offset")
OTHER = Weights(com_height=0.3, process_noise=3.0, measurement_noise=0.002, weight_capture=10.0, weight_rate=0.01)


@pytest.mark.parametrize("name", ["simulation", "reality"])
def test_the_default_gains_are_the_design_of_the_documented_weights(name):
    assert dataclasses.asdict(Weights()) == DESIGN_WEIGHTS
    designed = design(Weights()).parameters()
    parameters = PARAMETER_SETS[name]
    assert set(designed) == set(GAINS)
    for gain in GAINS:
        assert getattr(parameters, gain) == pytest.approx(designed[gain], rel=1e-13, abs=0.0), gain


@pytest.mark.parametrize("weights", [Weights(), OTHER])
def test_the_discretisations_are_the_closed_forms(weights):
    d = design(weights)
    w = math.sqrt(aldebaran.G / weights.com_height)
    assert d.omega == pytest.approx(w, rel=1e-15)
    c, s, e = math.cosh(w * H), math.sinh(w * H), math.exp(w * H)
    # the LIPM with the CoP (and an acceleration) held over the step: eqs. 3.2, 3.3 with constant p
    np.testing.assert_allclose(d.lipm.A, [[c, s / w], [w * s, c]], rtol=1e-13)
    np.testing.assert_allclose(d.lipm.B, [[1.0 - c, (c - 1.0) / (w * w)], [-w * s, s / w]], rtol=1e-9)
    A, B = lipm.transition(w, H)                      # what the core uses
    np.testing.assert_allclose(A, d.lipm.A, rtol=1e-13)
    np.testing.assert_allclose(B, d.lipm.B[:, 0], rtol=1e-9)
    # xi' = w (xi - kappa a), a' = u: xi(h) = e xi0 - kappa (e - 1) a0 - kappa u (e - 1 - w h) / w
    k = COP_PER_RAD
    np.testing.assert_allclose(d.regulator.A, [[e, -k * (e - 1.0)], [0.0, 1.0]], rtol=1e-12)
    np.testing.assert_allclose(d.regulator.B[:, 0], [-k * (e - 1.0 - w * H) / w, H], rtol=1e-9)
    Ar, Br = lipm.capture_transition(w, k, H)
    np.testing.assert_allclose(Ar, d.regulator.A, rtol=1e-12)
    np.testing.assert_allclose(Br, d.regulator.B[:, 0], rtol=1e-9)


def dare_residual(P, A, B, Q, R):
    gain = np.linalg.solve(R + B.T @ P @ B, B.T @ P @ A)
    return np.abs(A.T @ P @ A - A.T @ P @ B @ gain + Q - P).max() / np.abs(P).max()


@pytest.mark.parametrize("weights", [Weights(), OTHER])
def test_the_gains_solve_their_riccati_equations_as_scipy_does(weights):
    d = design(weights)
    A, C, G = d.lipm.A, np.array([[1.0, 0.0]]), d.lipm.B[:, 1:]
    # Kalman filter: the dual equation; predictor gain L = A P C' (C P C' + R)^-1
    Qn, Rn = G @ G.T * weights.process_noise ** 2, np.array([[weights.measurement_noise ** 2]])
    assert dare_residual(d.estimator_covariance, A.T, C.T, Qn, Rn) < 1e-9
    P = solve_discrete_are(A.T, C.T, Qn, Rn)
    np.testing.assert_allclose(d.L, A @ P @ C.T @ np.linalg.inv(C @ P @ C.T + Rn), rtol=1e-7)
    # LQR: K = (R + B' S B)^-1 B' S A
    Ar, Br = d.regulator.A, d.regulator.B
    Q, R = np.diag([weights.weight_capture, weights.weight_offset]), np.array([[weights.weight_rate]])
    assert dare_residual(d.regulator_cost, Ar, Br, Q, R) < 1e-9
    S = solve_discrete_are(Ar, Br, Q, R)
    np.testing.assert_allclose(d.K, np.linalg.solve(R + Br.T @ S @ Br, Br.T @ S @ Ar), rtol=1e-7)


@pytest.mark.parametrize("weights", [Weights(), OTHER])
def test_the_closed_loops_are_stable_and_their_poles_are_the_designs(weights):
    d = design(weights)
    estimator = np.linalg.eigvals(d.lipm.A - d.L @ np.array([[1.0, 0.0]]))
    regulator = np.linalg.eigvals(d.regulator.A - d.regulator.B @ d.K)
    np.testing.assert_allclose(np.sort_complex(estimator), np.sort_complex(d.estimator_poles), rtol=1e-9)
    np.testing.assert_allclose(np.sort_complex(regulator), np.sort_complex(d.regulator_poles), rtol=1e-9)
    assert np.all(np.abs(estimator) < 1.0) and np.all(np.abs(regulator) < 1.0)
    assert d.K[0, 0] < 0 < d.K[0, 1]     # a capture point ahead raises the ankle target; the offset returns
    BalanceParameters(**d.parameters())  # the parameters take every design in their ranges


def test_the_default_design_as_documented():
    d = design()
    assert d.L[:, 0] == pytest.approx([0.620, 15.04], abs=0.005) and d.K[0] == pytest.approx([-41.4, 33.1], abs=0.05)
    assert np.abs(d.estimator_poles) == pytest.approx([0.728, 0.728], abs=0.001)
    assert np.abs(d.regulator_poles) == pytest.approx([0.860, 0.860], abs=0.001)


def test_a_weight_out_of_range_is_refused_by_name():
    with pytest.raises(ValueError, match=r"^balance_controller design: weight measurement_noise = 0.0 m is not "
                                         r"within \[1e-05, 0.1\]$"):
        Weights(measurement_noise=0.0)


def test_the_command_prints_and_writes_the_gains_of_a_weighting(tmp_path, capsys):
    out = tmp_path / "gains.json"
    assert main(["--measurement-noise", "0.002", "--com-height", "0.3", "--process-noise", "3",
                 "--weight-capture", "10", "--weight-rate", "0.01", "--json", str(out)]) == 0
    gains = json.loads(out.read_text())
    assert gains == design(OTHER).parameters()
    printed = capsys.readouterr().out
    assert f"kalman_gain_velocity = {gains['kalman_gain_velocity']!r}" in printed
    assert f"-p balance_controller.lqr_gain_capture={gains['lqr_gain_capture']!r}" in printed
    with pytest.raises(SystemExit):
        main(["--weight-rate", "-1"])
    assert "weight weight_rate = -1.0 s2/rad2 is not within" in capsys.readouterr().err


@pytest.mark.parametrize("changes, message", [
    ({"kalman_gain_velocity": 900.0}, r"^balance_controller: parameters kalman_gain_position = 0.61987\d+, "
                                      r"kalman_gain_velocity = 900.0 1/s with omega = 6.13\d+ 1/s make the "
                                      r"estimator unstable \(pole magnitude 3.063 >= 1\)$"),
    ({"lqr_gain_capture": -0.01, "lqr_gain_offset": 0.0}, r"^balance_controller: parameters lqr_gain_capture = "
                                                          r"-0.01 rad/\(m.s\), lqr_gain_offset = 0.0 1/s .* make the "
                                                          r"regulator unstable"),
    ({"omega": 3.0}, r"^balance_controller: parameter omega = 3.0 1/s is outside \[4.42\d+, 9.90\d+\]$"),
    ({"lqr_gain_capture": 5.0}, r"^balance_controller: parameter lqr_gain_capture = 5.0 rad/\(m.s\) is outside "
                                r"\[-10000.0, 0.0\]$"),
])
def test_gains_out_of_range_or_unstable_are_refused_by_name(changes, message):
    with pytest.raises(ValueError, match=message):
        BalanceParameters(**changes)


def test_the_fmu_imports_neither_the_design_nor_python_control():
    import subprocess
    import sys

    code = ("import sys; import fmus.balance_controller.fmu; "
            "print(sorted(m for m in sys.modules if m == 'control' or m.startswith('control.') "
            "or m == 'fmus.balance_controller.design'))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"
