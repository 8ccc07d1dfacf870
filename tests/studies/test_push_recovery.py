"""studies/push_recovery: the bisection on a known threshold, the monotonicity check, the LIPM bound,
and one real trial each way (slow)."""

import math

import pytest

from fmus.balance_controller import lipm
from fmus.fmu_build.builder import components
from orchestrator.project_ssp import build_project_ssp
from studies import push_recovery as pr


@pytest.fixture(scope="module")
def project_ssp(project_fmu, tmp_path_factory):
    fmu_dir = [project_fmu(name) for name in components()][0].parent
    return build_project_ssp(tmp_path_factory.mktemp("push_ssp") / "nao_kick.ssp", fmu_dir=fmu_dir)[0]


def threshold_run(forward, backward):
    calls = []

    def run(trial):
        calls.append(trial)
        return trial.impulse > forward or trial.impulse < backward
    return run, calls


@pytest.mark.parametrize("sign, expected", [(1, 1.3), (-1, -0.8)])
def test_the_bisection_finds_the_threshold_to_its_tolerance(sign, expected):
    run, calls = threshold_run(1.3, -0.8)
    found = pr.bisect(run, "push", "simulation", 2.5, sign)
    assert abs(found) <= abs(expected) < abs(found) + pr.TOLERANCE
    assert len(calls) == 1 + math.ceil(math.log2(pr.HIGH / pr.TOLERANCE))
    assert all(c.start == 2.5 and c.parameter_set == "simulation" for c in calls)


def test_a_push_survived_at_the_brackets_top_is_reported_as_that():
    run, _ = threshold_run(10.0, -10.0)
    assert pr.bisect(run, "push", "reality", 2.5, 1) == pr.HIGH


def test_the_monotonicity_check_names_the_survivors_above_a_fall():
    def run(trial):
        return trial.impulse in (1.0, 2.0) or trial.impulse > 2.5
    assert pr.monotone_check(run, "push", "simulation", 2.5, 1, [0.5, 1.0, 1.5, 2.0, 2.5, 3.0]) == [1.5, 2.5]
    assert pr.monotone_check(lambda t: t.impulse > 1.2, "push", "simulation", 2.5, 1, [0.5, 1.0, 1.5, 2.0]) == []


def test_the_bound_is_the_lipms_largest_impulse_both_ways():
    bound = pr.capture_bound(0.002, -0.01, 0.263, lever=1.3)
    w = lipm.omega(0.263)
    assert bound.forward == pytest.approx(lipm.largest_impulse(0.002, -0.01, w, 0.07025, 0.1, 5.08, 1.3))
    assert bound.backward == pytest.approx(lipm.largest_impulse(0.002, -0.01, w, -0.03025, 0.1, 5.08, 1.3))
    assert bound.forward > 0 > bound.backward


def test_the_bisection_passes_the_controllers_overrides_to_every_trial():
    run, calls = threshold_run(1.0, -1.0)
    overrides = tuple(pr.CONTROLLERS["best_pid"][1].items())
    pr.bisect(run, "push", "simulation", 2.5, 1, overrides=overrides)
    assert calls and all(c.overrides == overrides for c in calls)
    assert dict(overrides)["pid_antiwindup.K_P"] == pytest.approx(0.0021, abs=1e-4)      # README "Studies"


def test_the_rows_of_each_set_and_controller():
    rows = pr.push_rows(["simulation", "reality"], ["nocontrol", "balance", "best_pid:simulation"])
    assert rows == [("pid", "simulation-nocontrol", 2.5), ("balance", "simulation", 2.5), ("best_pid", "simulation", 2.5),
                    ("pid", "simulation-nocontrol", 1.9), ("balance", "simulation", 1.9), ("best_pid", "simulation", 1.9),
                    ("pid", "reality-nocontrol", 2.5), ("balance", "reality", 2.5),
                    ("pid", "reality-nocontrol", 2.8), ("balance", "reality", 2.8)]
    with pytest.raises(SystemExit, match="unknown controller 'lqr'"):
        pr.push_rows(["simulation"], ["lqr"])


def test_the_kicks_start_of_each_set():
    assert (pr.kick_start("simulation"), pr.kick_start("reality-nocontrol")) == (1.9, 2.8)


@pytest.mark.slow
def test_a_real_trial_survives_a_small_push_and_falls_under_a_large_one(project_ssp):
    assert not pr.fell(project_ssp, pr.Trial("push", "reality-nocontrol", 2.5, 0.5))
    assert pr.fell(project_ssp, pr.Trial("push", "reality-nocontrol", 2.5, 3.0))
    x, v, height, lever = pr.state_at_push(project_ssp, "push", "reality-nocontrol", 2.5)
    assert 0.25 < height < 0.28 and 1.1 < lever < 1.5 and abs(x) < 0.02
    # a controller's overrides reach the trial: K_P beyond its range is refused
    with pytest.raises(Exception, match="K_P"):
        pr.fell(project_ssp, pr.Trial("push", "reality", 2.5, 0.5, (("pid_antiwindup.K_P", -1.0),)))
