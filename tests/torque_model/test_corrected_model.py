"""The thesis model corrected (parameter model = "corrected"): each of its four fixes against an
independent computation: the geometry of the elbow axis, the inertia about each joint axis from
the full A.2 tensor, the point mass's moment from r x m(a - g)."""

import numpy as np
import pytest

from fmus.nao_description import aldebaran, robot
from fmus.torque_model import thesis_model as tm
from fmus.torque_model.body_part_com import BodyPartCom
from fmus.torque_model.core import TorqueModel
from fmus.torque_model.kinematics import NaoKinematics
from fmus.torque_model.parameters import TorqueModelParameters

NAMES = list(robot.JOINT_NAMES)


@pytest.fixture(scope="module")
def kinematics():
    return NaoKinematics()


def placed(kinematics, **angles):
    q = np.zeros(len(NAMES))
    for name, value in angles.items():
        q[NAMES.index(name)] = value
    kinematics.place(q)
    return kinematics


def inertia_about_axis(kinematics, body, joint):
    """kg m^2 of `body` about the axis of `joint`: the whole A.2 tensor turned into the world, plus m d^2."""
    part = aldebaran.part_inertial(body)
    ixx, iyy, izz, ixy, ixz, iyz = part.inertia
    tensor = np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]])
    rotation = kinematics.frame(body).rotation
    point, axis = kinematics.joint_axis(joint)
    axis = axis / np.linalg.norm(axis)
    offset = kinematics.part_com(body) - point
    across = offset - (offset @ axis) * axis
    return float(axis @ rotation @ tensor @ rotation.T @ axis + part.mass * across @ across)


@pytest.mark.parametrize("side", "LR")
def test_4_20_the_elbow_axis_y_component_is_minus_cos_phi_sin_gamma(kinematics, side):
    rng = np.random.default_rng(4)
    for _ in range(5):
        phi = rng.uniform(*robot.JOINT_LIMITS[side + "ShoulderRoll"])
        gamma, alpha = rng.uniform(-1.5, 1.5), rng.uniform(-1.0, 1.5)
        beta = rng.uniform(*robot.JOINT_LIMITS[side + "ElbowRoll"])
        k = placed(kinematics, **{side + "ShoulderRoll": phi, side + "ElbowYaw": gamma, side + "ShoulderPitch": alpha,
                                  side + "ElbowRoll": beta})
        _, axis = k.joint_axis(side + "ElbowRoll")
        assert tm.elbow_axis_y(phi, gamma) == pytest.approx(axis[1] / np.linalg.norm(axis), abs=1e-12)
    inertias = {"alpha." + p: 0.0 for p in tm.ARM_PARTS} | {"beta.Forearm": 1e-4, "beta.Hand": 2e-4}
    moment = tm.corrected_arm_moment(inertias, alpha_dd=0.0, beta_dd=10.0, phi=0.3, gamma=0.7)
    assert moment == pytest.approx(3e-4 * -10.0 * -np.cos(0.3) * np.sin(0.7))


@pytest.mark.parametrize("side", "LR")
def test_4_18_4_25_4_28_4_29_the_steiner_terms_give_the_inertia_about_each_axis(kinematics, side):
    k = placed(kinematics, **{side + "ElbowYaw": 0.4, side + "ElbowRoll": 0.8 if side == "R" else -0.8,
                              side + "KneePitch": 0.9, side + "AnklePitch": -0.4, side + "HipPitch": -0.5})
    com = BodyPartCom(k)
    arm = tm.corrected_arm_inertias(side, {**com.arm(side), **com.corrections(side, "arm")}, gamma=0.4, delta=0.0)
    leg = tm.corrected_leg_inertias(side, {**com.leg(side), **com.corrections(side, "leg")})
    # the forearm turns about its own z axis (ElbowRoll), the tibia about its y (KneePitch), the ankle part and
    # the foot (AnkleRoll = 0) about their y (AnklePitch): the tensor's products drop out of u^T I u
    assert arm["beta.Forearm"] == pytest.approx(inertia_about_axis(k, side + "Forearm", side + "ElbowRoll"), rel=1e-9)
    assert leg["phi.Tibia"] == pytest.approx(inertia_about_axis(k, side + "Tibia", side + "KneePitch"), rel=1e-9)
    assert leg["psi.Ankle"] == pytest.approx(inertia_about_axis(k, side + "Ankle", side + "AnklePitch"), rel=1e-9)
    assert leg["psi.Foot"] == pytest.approx(inertia_about_axis(k, side + "Foot", side + "AnklePitch"), rel=1e-9)
    printed = tm.leg_inertias(side, com.leg(side))
    assert leg["phi.Tibia"] > printed["phi.Tibia"] and leg["psi.Foot"] > printed["psi.Foot"]
    assert all(leg[k] == printed[k] for k in printed if k not in ("phi.Tibia", "psi.Ankle", "psi.Foot"))


def test_4_31_corrected_is_the_point_masss_moment_from_the_ground():
    m, g = 5.08, aldebaran.G
    rng = np.random.default_rng(2)
    for _ in range(10):
        x, z, x_dd, z_dd = rng.uniform(-0.05, 0.05), rng.uniform(0.2, 0.3), rng.uniform(-3, 3), rng.uniform(-3, 3)
        r, a = np.array([x, 0.0, z]), np.array([x_dd, 0.0, z_dd])
        ground = np.cross(r, m * (a - np.array([0.0, 0.0, -g])))[1]       # M_ground = r x m (a - g_vec)
        assert tm.corrected_body_moment(m, x_dd, z_dd, x, z) + tm.static_moment(x, m, g) == pytest.approx(ground)
        assert tm.body_moment(m, x_dd, z_dd, x, z) != pytest.approx(tm.corrected_body_moment(m, x_dd, z_dd, x, z))


def test_printed_is_the_default_and_a_model_name_is_checked():
    assert TorqueModelParameters().model == "printed"
    with pytest.raises(ValueError, match=r"torque_model parameter model = 'fixed' is not one of \['printed', 'corrected'\]"):
        TorqueModelParameters(model="fixed")


def test_the_corrected_model_changes_only_the_thesis_moments():
    printed, corrected = TorqueModel(TorqueModelParameters()), TorqueModel(TorqueModelParameters(model="corrected"))
    stand = robot.keyframe_pose("kick-ready")
    for k in range(30):
        inputs = {f"q.{j}": stand[j] + (0.3 * np.sin(k / 4.0) if j in ("LShoulderPitch", "RHipPitch", "RKneePitch") else 0.0)
                  for j in NAMES}
        inputs.update({"acc.x": 0.5 * np.sin(k / 3.0), "acc.z": aldebaran.G})
        printed.step(inputs)
        corrected.step(inputs)
    a, b = printed.outputs(), corrected.outputs()
    assert a["zmp.rigid_body"] == b["zmp.rigid_body"] and a["zmp.cart_table"] == b["zmp.cart_table"]
    assert a["M.static"] == b["M.static"]
    assert a["M.body"] != b["M.body"] and a["M.leg"] != b["M.leg"] and a["zmp.model"] != b["zmp.model"]
