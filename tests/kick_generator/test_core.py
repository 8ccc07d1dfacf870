"""The core protocol and the kick's timeline: phases, kick duration, control window, t_lift, limits."""

import dataclasses

import numpy as np
import pytest

from fmus.kick_generator.core import OUTPUT_NAMES, KickGenerator
from fmus.kick_generator.parameters import CYCLE, PARAMETER_SETS, KickParameters
from fmus.kick_generator.sequencer import Phase
from fmus.nao_description import robot
from fmus.nao_description.poses import KICK_READY
from tests.kick_generator.mujoco_fk import commanded


def run(gen: KickGenerator, extra: int = 20) -> list[dict]:
    rows = []
    for _ in range(len(gen.targets) + extra):
        rows.append(gen.outputs())
        gen.step({})
    return rows


@pytest.fixture(scope="module", params=list(PARAMETER_SETS))
def kick(request):
    gen = KickGenerator(PARAMETER_SETS[request.param])
    return gen, run(gen)


def test_outputs_are_the_contract(kick):
    gen, rows = kick
    assert list(rows[0]) == list(OUTPUT_NAMES)
    assert set(OUTPUT_NAMES) == {f"q_ref.{j}" for j in robot.COMMANDED_JOINTS} | {
        "arm_ff", "phase", "control_enable", "t_lift"}
    assert all(type(r["phase"]) is int and type(r["control_enable"]) is bool and type(r["t_lift"]) is float
               for r in rows)


def test_time_and_steps():
    gen = KickGenerator()
    assert gen.time == 0.0
    for _ in range(7):
        gen.step({})
    assert gen.time == pytest.approx(0.07)
    gen.step()
    with pytest.raises(ValueError, match=r"kick generator has no inputs; got \['zmp'\]"):
        gen.step({"zmp": 0.0})


def test_phases_run_0_to_5_in_order_and_stay_done(kick):
    gen, rows = kick
    phases = [r["phase"] for r in rows]
    assert phases[0] == 0 and phases[-1] == 5
    assert np.all(np.diff(phases) >= 0)
    assert sorted(set(phases)) == [0, 1, 2, 3, 4, 5]
    assert phases.index(5) * CYCLE == pytest.approx(gen.duration)


def test_kick_phase_lasts_kick_duration(kick):
    gen, rows = kick
    kick_rows = [k for k, r in enumerate(rows) if r["phase"] == 3]
    assert len(kick_rows) * CYCLE == pytest.approx(gen.parameters.kick_duration) == pytest.approx(0.02)
    assert kick_rows == list(range(kick_rows[0], kick_rows[-1] + 1))


@pytest.mark.parametrize("kick_duration", [0.01, 0.05])
def test_other_kick_durations(kick_duration):
    gen = KickGenerator(dataclasses.replace(PARAMETER_SETS["simulation"], kick_duration=kick_duration))
    rows = run(gen, extra=0)
    assert sum(r["phase"] == 3 for r in rows) * CYCLE == pytest.approx(kick_duration)


def test_control_enable_is_true_for_300ms_from_the_kick_start(kick):
    gen, rows = kick
    enabled = [k for k, r in enumerate(rows) if r["control_enable"]]
    first_kick = next(k for k, r in enumerate(rows) if r["phase"] == 3)
    assert enabled[0] == first_kick
    assert enabled == list(range(first_kick, first_kick + 30))
    assert len(enabled) * CYCLE == pytest.approx(0.30)


def test_t_lift_is_minus_one_before_the_lift_then_its_time(kick, mujoco_fk):
    gen, rows = kick
    first_windup = next(k for k, r in enumerate(rows) if r["phase"] == 2)
    assert all(r["t_lift"] == -1.0 for r in rows[:first_windup])
    assert all(r["t_lift"] == pytest.approx(first_windup * CYCLE) for r in rows[first_windup:])

    def right_sole_above_left(tick):
        mujoco_fk.set(commanded(gen, tick))
        return mujoco_fk.site("RSole")[2] - mujoco_fk.site("LSole")[2]

    # the kicking sole is on the floor plane until t_lift and rises right after
    assert abs(right_sole_above_left(first_windup)) < 1e-9
    assert right_sole_above_left(first_windup + 2) > 1e-6


def test_every_target_is_within_the_joint_limits(kick):
    gen, rows = kick
    for r in rows:
        for joint in robot.COMMANDED_JOINTS:
            lo, hi = robot.JOINT_LIMITS[joint]
            assert lo <= r[f"q_ref.{joint}"] <= hi, joint


def test_starts_and_ends_in_the_kick_ready_pose(kick):
    gen, rows = kick
    for row in (rows[0], rows[-1]):
        for joint in robot.COMMANDED_JOINTS:
            assert row[f"q_ref.{joint}"] == pytest.approx(KICK_READY[joint], abs=1e-9), joint


def test_arm_ff_is_the_support_arm_target(kick):
    gen, rows = kick
    assert all(r["arm_ff"] == r["q_ref.LShoulderPitch"] for r in rows)
    balanced = next(k for k, r in enumerate(rows) if r["phase"] == 2)
    assert rows[balanced]["arm_ff"] == pytest.approx(gen.parameters.support_arm_pitch)


def test_kicking_arm_is_bent_during_the_kick(kick):
    gen, rows = kick
    row = next(r for r in rows if r["phase"] == 3)
    p = gen.parameters
    assert (row["q_ref.RShoulderRoll"], row["q_ref.RElbowYaw"], row["q_ref.RElbowRoll"]) == pytest.approx(
        (p.kick_arm_shoulder_roll, p.kick_arm_elbow_yaw, p.kick_arm_elbow_roll))


def test_kicking_foot_clears_the_floor_from_lift_to_landing(kick, mujoco_fk):
    """The speed-limited swing (straight joint-space steps) must not dip the sole into the floor."""
    gen, rows = kick
    lifted = next(s for s in gen.plan.segments if s.name == "lift").end_tick
    lower = next(s for s in gen.plan.segments if s.name == "lower").start_tick
    heights = []
    for tick in range(lifted, lower):
        mujoco_fk.set(commanded(gen, tick))
        heights.append(mujoco_fk.site("RSole")[2] - mujoco_fk.site("LSole")[2])
    assert min(heights) > 0.5 * gen.parameters.lift_height


def test_swing_path_wind_up_then_kick_forward(kick, mujoco_fk):
    gen, rows = kick
    p = gen.parameters
    kick_start = gen.plan.kick_tick
    reach = next(s for s in gen.plan.segments if s.name == "retract").start_tick

    def ankle_x(tick):
        mujoco_fk.set(commanded(gen, tick))
        return mujoco_fk.body("RFoot")[0][0] - mujoco_fk.body("LFoot")[0][0]

    start = ankle_x(0)
    assert ankle_x(kick_start) - start == pytest.approx(-p.windup_distance, abs=1e-9)
    assert ankle_x(reach) - start == pytest.approx(p.kick_reach, abs=1e-9)


def test_bad_parameters_object():
    with pytest.raises(ValueError, match="is not a KickParameters"):
        KickGenerator({"kick_duration": 0.02})


def test_unreachable_kick_names_the_segment_and_its_parameters():
    too_high = dataclasses.replace(KickParameters(), lift_height=0.08)
    with pytest.raises(ValueError) as error:
        KickGenerator(too_high)
    assert "phase 2 windup, segment 'lift' (set by lift_height)" in str(error.value)
    assert "right ankle at" in str(error.value)


def test_an_unreachable_balance_shift_names_the_parameters_that_place_it():
    """It named only the joint (LHipRoll), no parameter (found by the property tests)."""
    too_far = dataclasses.replace(KickParameters(), com_target_y=0.02)
    with pytest.raises(ValueError) as error:
        KickGenerator(too_far)
    assert str(error.value).startswith(
        "balance shift (set by com_target_x, com_target_y, kick_arm_shoulder_roll, kick_arm_elbow_yaw, "
        "kick_arm_elbow_roll, support_arm_pitch), iteration 2: left ankle at ")
    assert "needs LHipRoll = -0.4188 rad, outside its limits" in str(error.value)


def test_phase_5_is_extended_until_the_speed_limited_targets_arrive():
    """A 10 ms unshift asks the hip rolls for 0.31 rad in one cycle: the limited targets need more."""
    gen = KickGenerator(dataclasses.replace(PARAMETER_SETS["simulation"], unshift_duration=0.01))
    hip_roll = robot.COMMANDED_JOINTS.index("LHipRoll")
    end = gen.plan.end_tick
    jump = abs(gen.raw_targets[end, hip_roll] - gen.raw_targets[end - 1, hip_roll])
    cycles_needed = int(np.ceil(jump / (robot.SPEED_LIMITS["LHipRoll"] * CYCLE)))
    assert jump > 0.25 and len(gen.targets) - 1 - end >= cycles_needed - 1 > 0
    np.testing.assert_array_equal(gen.targets[-1], gen.raw_targets[-1])
    assert {r.phase for r in gen.clipped()} >= {Phase.RECOVER, Phase.DONE}
    rows = run(gen, extra=0)
    for joint in robot.COMMANDED_JOINTS:
        assert rows[-1][f"q_ref.{joint}"] == pytest.approx(KICK_READY[joint], abs=1e-9)
