"""TorqueModel through the core protocol: hand calculations end to end, wiring, errors."""

import math

import numpy as np
import pytest

from fmus.nao_description import aldebaran as A
from fmus.nao_description import robot
from fmus.torque_model.core import INPUT_NAMES, OUTPUT_NAMES, TorqueModel, start_inputs
from fmus.torque_model.parameters import TorqueModelParameters

from .test_thesis_model import left_arm_by_hand

G = 9.81


def pose_inputs(pose: dict[str, float], **extra) -> dict[str, float]:
    values = {f"q.{n}": pose[n] for n in robot.JOINT_NAMES}
    values.update(extra)
    return values


def test_outputs_before_the_first_step_are_the_start_pose_at_rest(mujoco_nao):
    model = TorqueModel()
    out = model.outputs()
    assert set(out) == set(OUTPUT_NAMES)
    assert model.time == 0.0
    mujoco_nao.place(robot.keyframe_pose("stand"))
    x_com = mujoco_nao.com()[0]
    assert out["com.x"] == pytest.approx(x_com, abs=1e-12)
    assert [out[n] for n in ("M.arm_l", "M.arm_r", "M.leg", "M.body")] == [0.0] * 4
    assert out["M.static"] == pytest.approx(-x_com * 4.78 * G, rel=1e-12)
    assert out["zmp.model"] == pytest.approx(x_com * 4.78 / 5.08, rel=1e-12)
    assert out["zmp.rigid_body"] == pytest.approx(x_com, abs=1e-12)


@pytest.mark.parametrize("pose_name", ["stand", "kick-ready"])
def test_static_pose_gives_m_static_minus_x_com_times_4_78_g(mujoco_nao, pose_name):
    pose = robot.keyframe_pose(pose_name)
    model = TorqueModel()
    for _ in range(3):
        model.step(pose_inputs(pose))
    mujoco_nao.place(pose)
    x_com = mujoco_nao.com()[0]                           # CoM by MuJoCo, in the LFoot frame
    out = model.outputs()
    assert out["M.static"] == pytest.approx(-x_com * 4.78 * 9.81, rel=1e-12)   # eq. 4.32
    assert out["M.total"] == pytest.approx(out["M.static"], abs=1e-12)         # nothing moves
    assert out["zmp.model"] == pytest.approx(-out["M.static"] / (5.08 * 9.81), rel=1e-12)   # eq. 5.1
    assert out["zmp.cart_table"] == pytest.approx(x_com, abs=1e-12)
    assert model.time == pytest.approx(0.03)


def test_arm_turning_about_the_shoulder_gives_eq_4_20_by_hand():
    # left arm: ShoulderRoll = ElbowYaw = WristYaw = 0, ElbowRoll = -0.5; ShoulderPitch
    # alpha(t) = 0.2 + alpha_dd t^2 / 2, so the backward differences give alpha_dd from the third sample
    alpha_dd, beta, a = 8.0, -0.5, 0.55
    r = left_arm_by_hand(beta)
    inertia = sum(A.part_inertial("L" + p).inertia[1] + A.part_inertial("L" + p).mass * r[f"Shoulder-{p}"] ** 2
                  for p in ("Shoulder", "Biceps", "Elbow", "Forearm", "Hand"))
    by_hand = -inertia * alpha_dd                                                   # eq. 4.20
    pose = dict(robot.keyframe_pose("stand"), LShoulderRoll=0.0, LElbowYaw=0.0, LElbowRoll=beta, LWristYaw=0.0)
    model = TorqueModel()
    raw, filtered = [], []
    for k in range(8):
        pose["LShoulderPitch"] = 0.2 + 0.5 * alpha_dd * (k * 0.01) ** 2
        model.step(pose_inputs(pose))
        raw.append(model.raw_moments["M.arm_l"])
        filtered.append(model.outputs()["M.arm_l"])
    assert raw[0] == 0.0
    assert raw[1] == pytest.approx(by_hand / 2, rel=1e-9)         # (rate_1 - 0) / dt = alpha_dd / 2
    assert raw[2:] == pytest.approx([by_hand] * 6, rel=1e-9)
    # low-pass 0.55 (5.1.8) from the first sample: y_k = a y_(k-1) + (1 - a) x_k
    expected, y = [], None
    for x in raw:
        y = x if y is None else a * y + (1 - a) * x
        expected.append(y)
    assert filtered == pytest.approx(expected, rel=1e-12)
    out = model.outputs()
    assert out["M.arm_r"] == 0.0 and out["M.leg"] == 0.0


def test_kicking_leg_hip_acceleration_enters_m_leg_and_the_support_leg_does_not():
    pose = robot.keyframe_pose("kick-ready")
    model = TorqueModel()
    for k in range(4):
        pose = dict(pose, RHipPitch=-0.5 + 2.0 * (k * 0.01) ** 2, LHipPitch=-0.5 - 3.0 * (k * 0.01) ** 2)
        model.step(pose_inputs(pose))
    # theta_dd = 4 rad/s^2, M.leg = -I_theta * 4 (< 0); the left (support) leg is not in eq. 4.30
    assert model.raw_moments["M.leg"] < 0
    reference = TorqueModel()
    pose = robot.keyframe_pose("kick-ready")
    for k in range(4):
        pose = dict(pose, RHipPitch=-0.5 + 2.0 * (k * 0.01) ** 2)
        reference.step(pose_inputs(pose))
    assert model.raw_moments["M.leg"] == pytest.approx(reference.raw_moments["M.leg"], rel=1e-12)


def test_body_moment_4_31_follows_its_0_65_low_pass():
    model = TorqueModel()
    pose = robot.keyframe_pose("kick-ready")
    model.step(pose_inputs(pose, **{"acc.x": 0.0, "acc.z": G}))
    com = model.outputs()
    responses = []
    for _ in range(10):
        model.step(pose_inputs(pose, **{"acc.x": 0.8, "acc.z": G + 0.3}))
        responses.append(model.outputs()["M.body"])
    step = -5.08 * 0.8 * com["com.z"] - 5.08 * 0.3 * com["com.x"]           # eq. 4.31
    assert responses == pytest.approx([step * (1 - 0.65 ** (k + 1)) for k in range(10)], rel=1e-9)


def test_fsr_zmp_of_the_left_foot():
    model = TorqueModel()
    model.step({"fsr.L.FL": 1.0, "fsr.L.FR": 1.0, "fsr.R.FL": 5.0})
    assert model.outputs()["zmp.fsr"] == pytest.approx(2 * 0.07025 / 5.08, rel=1e-12)   # 6.1, 6.2


def test_inputs_keep_their_last_value():
    model = TorqueModel()
    model.step({"fsr.L.RL": 2.0})
    model.step({})
    assert model.inputs["fsr.L.RL"] == 2.0
    assert model.outputs()["zmp.fsr"] == pytest.approx(-0.03025 * 2.0 / 5.08, rel=1e-12)


def test_start_inputs_cover_every_input():
    assert set(start_inputs()) == set(INPUT_NAMES)
    assert len([n for n in INPUT_NAMES if n.startswith("q.")]) == 24


@pytest.mark.parametrize("inputs,message", [
    ({"q.LKnee": 0.1}, r"unknown inputs \['q.LKnee'\]"),
    ({"acc.x": math.nan}, "input acc.x = nan is not a finite number"),
    ({"q.HeadYaw": math.inf}, "input q.HeadYaw = inf is not a finite number"),
    ({"fsr.L.FL": "1.0"}, "input fsr.L.FL = '1.0' is not a number"),
])
def test_bad_input_is_refused_naming_it_and_changes_nothing(inputs, message):
    model = TorqueModel()
    before = model.outputs()
    with pytest.raises(ValueError, match=message):
        model.step(inputs)
    assert model.outputs() == before and model.time == 0.0


@pytest.mark.parametrize("changes,message", [
    ({"tau_body": 1.0}, r"tau_body.*\[0, 1\)"),
    ({"tau_meaning": "seconds"}, "tau_meaning = 'seconds' is not one of"),
    ({"cart_table_cutoff": 60.0}, "cart_table_cutoff = 60.0 is outside"),
    ({"rigid_body_crossover": 49.0, "cycle": 0.02}, "below the Nyquist frequency 25.0 Hz"),
    ({"m_without_foot": 6.0}, "m_without_foot = 6.0 kg exceeds m_nao"),
    ({"rigid_body_clamp": 1}, "rigid_body_clamp = 1 must be a bool"),
    ({"rigid_body_base": "gps"}, "rigid_body_base = 'gps' is not one of"),
    ({"m_nao": math.nan}, "m_nao = nan is not a finite number"),
])
def test_bad_parameter_is_refused_naming_it(changes, message):
    with pytest.raises(ValueError, match=message):
        TorqueModelParameters(**changes)


def test_time_constant_reading_slows_the_filters():
    fast = TorqueModel()
    slow = TorqueModel(TorqueModelParameters(tau_meaning="time_constant"))
    pose = robot.keyframe_pose("kick-ready")
    for model in (fast, slow):
        model.step(pose_inputs(pose))
        model.step(pose_inputs(pose, **{"acc.x": 1.0}))
    raw = fast.raw_moments["M.body"]
    assert fast.outputs()["M.body"] == pytest.approx(0.35 * raw, rel=1e-9)
    assert slow.outputs()["M.body"] == pytest.approx((1 - np.exp(-0.01 / 0.65)) * raw, rel=1e-9)


def test_not_a_parameter_object_is_refused():
    with pytest.raises(ValueError, match="is not a TorqueModelParameters"):
        TorqueModel({"tau_body": 0.65})


def straight_leg_run(knee: float, steps: int = 8) -> list[dict[str, float]]:
    """The stand pose with the support ankle at 0 and the knee at `knee`, arms swinging, the IMU
    off rest: every output after each step."""
    model = TorqueModel()
    rows = []
    for k in range(steps):
        inputs = dict(start_inputs(), **{"q.LKneePitch": knee, "q.LAnklePitch": 0.0, "acc.x": 0.3 * math.sin(k),
                                         "q.RShoulderPitch": 1.4 + 0.05 * k, "gyro.y": 0.1 * math.cos(k)})
        model.step(inputs)
        rows.append(model.outputs())
    return rows


def test_a_straight_support_leg_is_estimated_and_continuous_through_the_singular_pose():
    """q.LKneePitch = q.LAnklePitch = 0 is a legal pose. The support leg's Jacobian is singular
    there (hip, knee and ankle pitch axes parallel and in one plane), a limit of solving the foot
    constraint, not of the robot: the estimates there are numbers, and a knee a micro-radian
    either side gives the same to 1e-6 (the exact solve gave tens of mm apart, clamped)."""
    straight = straight_leg_run(0.0)
    assert all(math.isfinite(v) for row in straight for v in row.values())
    for knee in (1e-6, -1e-6):
        for row, row_straight in zip(straight_leg_run(knee), straight):
            for name in ("zmp.rigid_body", "zmp.rigid_body_y"):
                assert row[name] == pytest.approx(row_straight[name], abs=1e-6), (knee, name)


def test_the_support_leg_solve_is_exact_where_well_posed_and_least_squares_where_not():
    from fmus.torque_model.rigid_body import LEG_CORRECTION_LIMIT, LEG_RCOND, support_leg_accelerations

    rng = np.random.default_rng(3)
    leg, measured = rng.normal(size=(6, 6)), rng.normal(size=6)
    demand = leg @ (measured + 10.0 * rng.normal(size=6))
    # the exact solution (Eigen's LU, to rounding: LAPACK's pivots the same way, sums in another order)
    np.testing.assert_allclose(support_leg_accelerations(leg, demand, measured), np.linalg.solve(leg, demand),
                               rtol=1e-13, atol=1e-13)
    # rank 5: the null direction keeps the measured acceleration, the rest fits the demand best
    u, sigma, vt = np.linalg.svd(leg)
    singular = (u * np.array([*sigma[:5], 0.0])) @ vt
    result = support_leg_accelerations(singular, demand, measured)
    null = vt[5]
    assert null @ result == pytest.approx(null @ measured, abs=1e-12)
    best = np.linalg.lstsq(singular, demand, rcond=None)[0]
    assert np.linalg.norm(singular @ result - demand) == pytest.approx(np.linalg.norm(singular @ best - demand))
    # nearly singular (below LEG_RCOND) with signals a little inconsistent along the direction it
    # hardly determines: the exact solution would correct by 1 / sigma_min; treated as singular
    nearly = (u * np.array([*sigma[:5], 0.1 * LEG_RCOND * sigma[0]])) @ vt
    inconsistent = nearly @ (measured + rng.normal(size=6)) + 0.5 * u[:, 5]
    assert np.abs(np.linalg.solve(nearly, inconsistent) - measured).max() > LEG_CORRECTION_LIMIT
    result = support_leg_accelerations(nearly, inconsistent, measured)
    assert null @ result == pytest.approx(null @ measured, abs=1e-9)


def test_a_singular_rigid_body_solve_names_the_support_leg_and_the_time(monkeypatch):
    model = TorqueModel()
    model.step(start_inputs())

    def singular(*args, **kwargs):
        raise np.linalg.LinAlgError("Singular matrix")

    monkeypatch.setattr(model, "rigid_body", singular)
    with pytest.raises(ValueError, match=r"torque_model: the rigid-body ZMP at t = 0.02 s has no solution \(Singular "
                                         r"matrix\) for the support leg at q.LHipYawPitch = 0.0, .*q.LKneePitch = 0.8, "
                                         r".*q.LAnkleRoll = 0.0 rad"):
        model.step(start_inputs())
