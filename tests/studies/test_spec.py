"""The study file: what it accepts, and one line naming the file, the key and the value for what it does not."""

from __future__ import annotations

import math

import pytest

from orchestrator.errors import UserError
from studies.spaces import Choice, Fixed, Range, sweep_points
from studies.spec import Constraint, Goal, best_row, load, pareto_front

from .conftest import write_study


def test_a_full_study_file(tmp_path):
    study = load(write_study(tmp_path, '''
[study]
name = "gains"
ssp = "sub/other.ssp"
parameter_set = "simulation"
stop_time = 2.5
[parameters]
"pid_antiwindup.K_P" = { low = 0.1, high = 10.0, log = true, steps = 3 }
"pid_antiwindup.T_n" = { values = [0.05, 0.5] }
"nao_plant.seed" = 3
[figures.arm_peak]
output = "nao_plant.q.LShoulderPitch"
reduce = "peak"
window = [1.0, 2.0]
[goal]
objectives = { rms_truth_zmp = "minimize", ball_speed = "maximize" }
constraints = ["not fallen", "zmp_margin >= 0.005", "peak_truth_zmp <= 0.08"]
[tune]
trials = 12
sampler = "nsga2"
seed = 4
'''))
    assert study.name == "gains" and study.is_tuning
    assert study.ssp == (tmp_path / "sub" / "other.ssp").resolve()
    assert study.stop_time == "5/2"
    assert study.spaces["pid_antiwindup.K_P"] == Range(0.1, 10.0, True, None, 3)
    assert study.spaces["pid_antiwindup.K_P"].points() == [0.1, 1.0, 10.0]
    assert study.spaces["pid_antiwindup.T_n"] == Choice((0.05, 0.5))
    assert study.spaces["nao_plant.seed"] == Fixed(3)
    assert study.reductions[0].window == (1.0, 2.0) and "arm_peak" in study.figure_names
    assert study.goal.objectives == (("rms_truth_zmp", "minimize"), ("ball_speed", "maximize"))
    assert [c.bound for c in study.goal.constraints] == ["not", ">=", "<="]
    assert study.tuning.trials == 12 and study.tuning.sampler == "nsga2" and study.tuning.seed == 4


def test_the_name_defaults_to_the_files_and_a_sweep_is_the_grid(tmp_path):
    study = load(write_study(tmp_path, '''
[parameters]
"kick_generator.kick_speed_fraction" = { low = 0.6, high = 1.0, step = 0.1 }
"pid_antiwindup.K_P" = { values = [0.0, 0.2] }
''', name="speed-grid.toml"))
    assert study.name == "speed-grid" and not study.is_tuning and study.stop_time == "kick"
    points = sweep_points(study.spaces)
    # 0.6 + k * 0.1 as the decimals written, not 0.7000000000000001 (kick durations must be whole cycles)
    assert [p["kick_generator.kick_speed_fraction"] for p in points[::2]] == [0.6, 0.7, 0.8, 0.9, 1.0]
    assert points[:2] == [{"kick_generator.kick_speed_fraction": 0.6, "pid_antiwindup.K_P": 0.0},
                          {"kick_generator.kick_speed_fraction": 0.6, "pid_antiwindup.K_P": 0.2}]


def test_an_integer_range_stays_integer():
    assert Range(1.0, 4.0, integer=True, steps=None, step=1.0).points() == [1, 2, 3, 4]


@pytest.mark.parametrize("body, key, says", [
    ('[parameters]\n"K_P" = 1.0\n', "parameters.K_P", "not <component>.<variable>"),
    ('[parameters]\n"pid.K_P" = { low = 2.0, high = 1.0, steps = 2 }\n', "parameters.pid.K_P", "low = 2.0 is not below high = 1.0"),
    ('[parameters]\n"pid.K_P" = { low = 0.0, high = 1.0, log = true }\n', "parameters.pid.K_P", "log = true needs low > 0, not 0.0"),
    ('[parameters]\n"pid.K_P" = { low = 0.1, high = 1.0, steps = 0 }\n', "parameters.pid.K_P.steps", "0 is not at least 1"),
    ('[parameters]\n"pid.K_P" = { low = 0.1, high = 1.0, spread = 2 }\n', "parameters.pid.K_P.spread", "unknown key"),
    ('[parameters]\n"pid.K_P" = { values = [] }\n', "parameters.pid.K_P.values", "[] is not a list of values"),
    ('[parameters]\n"pid.K_P" = { high = 1.0 }\n', "parameters.pid.K_P", "a range needs low and high"),
    ('[study]\nstop_time = -1\n[parameters]\n"pid.K_P" = 1\n', "study.stop_time", "-1: a stop time must be positive"),
    ('[study]\norder = "random"\n[parameters]\n"pid.K_P" = 1\n', "study.order", "'random' is not one of jacobi, gauss-seidel"),
    ('[study]\nname = "a b"\n[parameters]\n"pid.K_P" = 1\n', "study.name", "'a b' is not a name"),
    ("[parameters]\n", "[parameters]", "nothing to vary"),
    ('[sweep]\n', "sweep", "unknown key"),
    ('[parameters]\n"pid.K_P" = { values = [1] }\n[tune]\ntrials = 3\n', "[tune]", "tuning needs a [goal]"),
    ('[parameters]\n"pid.K_P" = { values = [1] }\n[goal]\nobjectives = { speed = "maximize" }\n',
     "goal.objectives.speed", "not a figure"),
    ('[parameters]\n"pid.K_P" = { values = [1] }\n[goal]\nobjectives = { ball_speed = "up" }\n',
     "goal.objectives.ball_speed", "'up' is not \"minimize\" or \"maximize\""),
    ('[parameters]\n"pid.K_P" = { values = [1] }\n[goal]\nobjectives = { ball_speed = "maximize" }\nconstraints = ["fallen == 0"]\n',
     "goal.constraints", "'fallen == 0' is not"),
    ('[parameters]\n"pid.K_P" = { values = [1] }\n[goal]\nobjectives = { ball_speed = "maximize" }\n'
     'constraints = ["not fallen"]\n[tune]\nsampler = "cmaes"\n', "tune.sampler", "cmaes takes no constraints"),
    ('[parameters]\n"pid.K_P" = 1\n[goal]\nobjectives = { ball_speed = "maximize" }\n[tune]\n', "[parameters]",
     "nothing to tune"),
    ('[parameters]\n"pid.K_P" = { values = [1] }\n[output]\nplots = ["nothing"]\n', "output.plots", "'nothing' is not a figure"),
    ('[parameters]\n"pid.K_P" = 1\n[figures.x]\noutput = "nao_plant.q.LHipPitch"\nreduce = "median"\n',
     "figures.x.reduce", "'median' is not one of min, max, mean, rms, peak, final"),
    ('[parameters]\n"pid.K_P" = 1\n[figures.ball_speed]\noutput = "a.b"\nreduce = "max"\n',
     "figures.ball_speed", "a built-in figure already"),
    ("[parameters\n", "", "not TOML"),
])
def test_a_bad_study_file_is_one_line_naming_the_key(tmp_path, body, key, says):
    path = write_study(tmp_path, body)
    with pytest.raises(UserError) as raised:
        load(path)
    message = str(raised.value)
    assert "\n" not in message
    assert message.startswith(f"{path}: {key}")
    assert says in message


def test_a_missing_file_and_bytes_that_are_not_text(tmp_path):
    with pytest.raises(UserError, match="no such study file"):
        load(tmp_path / "nothing.toml")
    (tmp_path / "bytes.toml").write_bytes(b"[study]\nname = \"\xff\"\n")
    with pytest.raises(UserError, match=r"byte 0xff is not UTF-8"):
        load(tmp_path / "bytes.toml")


def test_constraint_violations_follow_optunas_sign():
    figures = {"fallen": False, "zmp_margin": 0.003, "peak_truth_zmp": 0.09, "ball_speed": None}
    assert Constraint("not fallen", "fallen", "not").violation(figures) == 0.0
    assert Constraint("not fallen", "fallen", "not").violation({"fallen": True}) == 1.0
    assert Constraint("", "zmp_margin", ">=", 0.005).violation(figures) == pytest.approx(0.002)
    assert Constraint("", "peak_truth_zmp", "<=", 0.08).violation(figures) == pytest.approx(0.01)
    assert Constraint("", "ball_speed", ">=", 1.0).violation(figures) == 1.0          # not measured
    assert Constraint("", "zmp_margin", ">=", 0.0).violation({"zmp_margin": math.nan}) == 1.0


def test_the_best_row_is_feasible_and_on_the_pareto_front():
    goal = Goal((("ball_speed", "maximize"), ("peak_truth_zmp", "minimize")),
                (Constraint("not fallen", "fallen", "not"),))
    rows = [dict(number=0, status="complete", fallen=False, ball_speed=1.0, peak_truth_zmp=0.05),
            dict(number=1, status="fallen", fallen=True, ball_speed=2.0, peak_truth_zmp=0.01),
            dict(number=2, status="complete", fallen=False, ball_speed=1.2, peak_truth_zmp=0.07),
            dict(number=3, status="complete", fallen=False, ball_speed=1.2, peak_truth_zmp=0.06),
            dict(number=4, status="failed", fallen=None, ball_speed=None, peak_truth_zmp=None),
            dict(number=5, status="complete", fallen=False, ball_speed=0.9, peak_truth_zmp=0.06)]
    assert best_row(rows, goal)["number"] == 3        # fastest feasible; the tie broken by the lower peak
    assert sorted(r["number"] for r in pareto_front(rows, goal)) == [0, 3]
    assert best_row([rows[1], rows[4]], goal) is None
