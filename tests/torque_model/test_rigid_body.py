"""The rigid-body ZMP against MuJoCo: at rest, standing with the arms swinging, clamping."""

import math

import numpy as np
import pytest

from fmus.nao_description import aldebaran as A
from fmus.nao_description import robot
from fmus.torque_model.kinematics import NaoKinematics
from fmus.torque_model.rigid_body import RigidBodyZmp

from .standing_simulation import simulate

RESOLUTION = math.radians(0.1)
REST_ACC = np.array([0.0, 0.0, A.G])


def estimator(**options):
    kinematics = NaoKinematics()
    options = {"jerk_psd": 100.0, "encoder_resolution": RESOLUTION, **options}
    return kinematics, RigidBodyZmp(kinematics, 0.01, **options)


def run(samples, **options):
    kinematics, rigid = estimator(**options)
    zmp = []
    for s in samples:
        q = np.array([s.inputs[f"q.{n}"] for n in robot.JOINT_NAMES])
        kinematics.place(q)
        acc = np.array([s.inputs[f"acc.{a}"] for a in "xyz"])
        gyro = np.array([s.inputs[f"gyro.{a}"] for a in "xyz"])
        zmp.append(rigid(q, acc, gyro))
    return np.array(zmp)


def rms_error(samples, zmp, skip=50):
    """RMS (x, y) error in m, after the estimator's start-up (0.5 s)."""
    cop = np.array([s.cop for s in samples])
    return np.sqrt(np.mean((zmp - cop)[skip:] ** 2, axis=0))


@pytest.mark.parametrize("base_motion", ["complementary", "imu", "kinematic"])
def test_at_rest_the_zmp_is_the_com_projection_from_mujoco(mujoco_nao, base_motion):
    pose = robot.keyframe_pose("kick-ready")
    kinematics, rigid = estimator(base_motion=base_motion)
    q = np.array([pose[n] for n in robot.JOINT_NAMES])
    for _ in range(5):
        kinematics.place(q)
        zmp = rigid(q, REST_ACC, np.zeros(3))
    mujoco_nao.place(pose)
    np.testing.assert_allclose(zmp, mujoco_nao.com()[:2], atol=1e-9)


@pytest.fixture(scope="module")
def swinging_1hz():
    return simulate(amplitude=0.3, frequency=1.0)


@pytest.fixture(scope="module")
def swinging_held_commands():
    return simulate(amplitude=0.3, frequency=0.5, hold_commands=True)


def test_standing_with_arms_swinging_1_hz_rms_below_2_mm(swinging_1hz):
    cop = np.array([s.cop for s in swinging_1hz])
    assert np.ptp(cop[:, 0]) > 0.025, "the swing must move the CoP (test of something)"
    error = rms_error(swinging_1hz, run(swinging_1hz))
    assert error[0] < 0.002, f"x RMS {error[0] * 1000:.2f} mm"
    assert error[1] < 0.002, f"y RMS {error[1] * 1000:.2f} mm"


def test_standing_with_commands_held_for_10_ms_rms_below_2_mm(swinging_held_commands):
    # servo targets that step every 10 ms make the accelerometer see torque steps the
    # encoders' difference quotients average out: the complementary base handles it
    error = rms_error(swinging_held_commands, run(swinging_held_commands))
    assert error[0] < 0.002, f"x RMS {error[0] * 1000:.2f} mm"


@pytest.mark.parametrize("base_motion", ["complementary", "imu", "kinematic"])
def test_every_base_motion_is_right_without_quantisation(base_motion):
    exact = simulate(amplitude=0.3, frequency=1.0, duration=2.0, resolution=0.0)
    error = rms_error(exact, run(exact, base_motion=base_motion))
    assert error[0] < 0.002, f"{base_motion}: x RMS {error[0] * 1000:.2f} mm"


def test_the_zmp_is_clamped_into_the_support_polygon():
    pose = robot.keyframe_pose("kick-ready")
    kinematics, rigid = estimator(base_motion="imu")
    q = np.array([pose[n] for n in robot.JOINT_NAMES])
    for acc_x in (0.0, 0.0, 20.0):           # the torso jerked forward at 2 g: the CoP runs to the heels
        kinematics.place(q)
        zmp = rigid(q, REST_ACC + [acc_x, 0, 0], np.zeros(3))
    heel = min(x for x, _ in A.FSR_POSITIONS["L"].values())
    assert rigid.unclamped[0] < heel - 0.05
    assert zmp[0] == pytest.approx(heel, abs=1e-3)
    kinematics, unclamped = estimator(base_motion="imu", clamp=False)
    for acc_x in (0.0, 0.0, 20.0):
        kinematics.place(q)
        free = unclamped(q, REST_ACC + [acc_x, 0, 0], np.zeros(3))
    np.testing.assert_allclose(free, rigid.unclamped, atol=1e-12)


def test_support_polygon_spans_both_feet_only_while_the_right_foot_is_down():
    kinematics, rigid = estimator()
    stand = robot.keyframe_pose("kick-ready")
    kinematics.place(np.array([stand[n] for n in robot.JOINT_NAMES]))
    both = rigid.support_polygon()
    assert len(both) == 6 and both[:, 1].min() < -0.12       # the outer corners of the two soles
    lifted = dict(stand, RHipPitch=-0.8, RKneePitch=1.4, RAnklePitch=-0.6)
    kinematics.place(np.array([lifted[n] for n in robot.JOINT_NAMES]))
    left = rigid.support_polygon()
    expected = {(x, y) for x, y in A.FSR_POSITIONS["L"].values()}
    assert {tuple(p) for p in left} == expected


def test_a_motion_the_floor_would_have_to_pull_gives_the_com_projection(mujoco_nao):
    # specific force 5 m/s2 downwards: the torso accelerates down faster than g, the RNEA
    # wants a negative normal force; there is no CoP then, the estimate falls back on the CoM
    pose = robot.keyframe_pose("kick-ready")
    kinematics, rigid = estimator(base_motion="imu", clamp=False)
    q = np.array([pose[n] for n in robot.JOINT_NAMES])
    for acc in (REST_ACC, np.array([0.0, 0.0, -5.0])):
        kinematics.place(q)
        zmp = rigid(q, acc, np.zeros(3))
    mujoco_nao.place(pose)
    np.testing.assert_allclose(zmp, mujoco_nao.com()[:2], atol=1e-12)


def _rotation(rng) -> np.ndarray:
    q, r = np.linalg.qr(rng.normal(size=(3, 3)))
    return q * np.sign(np.diag(r))          # a proper orthonormal basis (det +-1 does not matter here)


def test_the_written_out_imu_base_acceleration_is_the_vector_formula():
    # base origin acceleration = R_imu acc + R^T g - alpha x r - w x (w x r), minus w x v (Pinocchio's
    # spatial acceleration), in numpy: an independent writing of the same formula
    _, rigid = estimator(base_motion="imu")
    rng = np.random.default_rng(3)
    r_imu, r = np.array(rigid._imu_rotation), np.array(rigid._imu_offset)
    for _ in range(200):
        rotation, acc, alpha, v = _rotation(rng), rng.normal(size=3) * 10, rng.normal(size=3) * 5, rng.normal(size=6)
        linear, omega = v[:3], v[3:]
        expected = (r_imu @ acc + rotation.T @ rigid.gravity - np.cross(alpha, r)
                    - np.cross(omega, np.cross(omega, r)) - np.cross(omega, linear))
        got = rigid._imu_base_linear(acc.tolist(), v.tolist(), alpha.tolist(), rotation.tolist())
        np.testing.assert_allclose(got, expected, rtol=0, atol=1e-12)


def test_the_complementary_blend_keeps_the_imu_laterally_and_blends_sagittally():
    # world x, z: low-passed kinematic + (IMU - low-passed IMU); world y: the IMU's alone
    _, rigid = estimator()
    twin = estimator()[1]
    rng = np.random.default_rng(5)
    for _ in range(50):
        rotation, kinematic, imu = _rotation(rng), rng.normal(size=3), rng.normal(size=3)
        low_kinematic = np.array(twin.low_pass_kinematic(kinematic))
        low_imu = np.array(twin.low_pass_imu(imu))
        blended = rotation @ (low_kinematic + imu - low_imu)
        blended[1] = (rotation @ imu)[1]
        got = rigid._complementary(kinematic.tolist(), imu.tolist(), rotation.tolist())
        np.testing.assert_allclose(got, rotation.T @ blended, rtol=0, atol=1e-12)
