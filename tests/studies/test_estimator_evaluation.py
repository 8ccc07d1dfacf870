"""The evaluation's figures by hand, and the closed-loop kick against the plant's truth (slow)."""

import numpy as np
import pytest

from studies.estimator_evaluation import SET_NAMES, lag, run_closed_loop, score, scores

DT = 0.01


@pytest.mark.parametrize("delay", [0, 3, -2, 17])
def test_lag_of_a_shifted_copy_is_its_shift(delay):
    t = np.arange(300) * DT
    truth = np.sin(2 * np.pi * 0.7 * t) + 0.3 * np.sin(2 * np.pi * 2.3 * t)
    estimate = np.sin(2 * np.pi * 0.7 * (t - delay * DT)) + 0.3 * np.sin(2 * np.pi * 2.3 * (t - delay * DT))
    assert lag(estimate, truth, DT) == pytest.approx(delay * DT)


def test_score_rms_and_peak_by_hand():
    truth = np.array([0.0, 0.01, 0.0, -0.01])
    s = score(truth + np.array([0.003, -0.004, 0.0, 0.0]), truth, DT)
    assert s.rms == pytest.approx(np.sqrt((0.003 ** 2 + 0.004 ** 2) / 4))
    assert s.peak == pytest.approx(0.004)


def test_a_standing_truth_has_no_lag():
    assert score(np.full(20, 0.0121), np.full(20, 0.012), DT).lag is None


@pytest.mark.slow
@pytest.mark.parametrize("set_name", SET_NAMES)
def test_closed_loop_kick_rigid_body_zmp_within_the_issues_bounds(set_name):
    recording = run_closed_loop(set_name)
    assert not recording.fallen
    assert set(recording.phase) == {0, 1, 2, 3, 4, 5}, "the whole kick was recorded"
    truth = recording.plant["truth.zmp.x"]
    assert np.ptp(truth) > 0.05, "the kick moves the CoP by centimetres"
    whole = scores(recording, "whole")["zmp.rigid_body"]
    standing = scores(recording, "standing")["zmp.rigid_body"]
    assert whole.rms < 0.010, f"RMS over the whole kick {whole.rms * 1000:.2f} mm"
    assert standing.rms < 0.002, f"RMS standing {standing.rms * 1000:.2f} mm"
