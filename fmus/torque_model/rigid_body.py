"""The ZMP from the full multibody dynamics (beyond the thesis): Pinocchio's RNEA base wrench.

From the measured signals only (joint angles, torso IMU):

1. pose: the measured angles, the free-flyer base placed so that the left (support) foot
   lies flat on the floor (kinematics.py);
2. joint rates and accelerations: a steady-state Kalman tracker per joint (white jerk,
   measurement noise of the 0.1-degree encoder quantisation, filters.py) instead of raw
   double differences, whose quantisation noise alone is tens of mm of ZMP;
3. base twist: from the flat-foot constraint J_foot v = 0;
4. base acceleration (`base_motion`):
   - 'kinematic': from the flat-foot constraint J_foot a + Jdot_foot v = 0;
   - 'imu': angular from the gyro's backward difference, linear from the accelerometer
     (specific force, gravity removed with the kinematic orientation);
   - 'complementary' (default): angular from the gyro; linear, sagittal (world x, z): the
     constraint's below the crossover + the accelerometer's above it (second-order
     Butterworth pair, sums to 1); lateral (world y): the accelerometer's. The accelerometer
     sees the torso's instant reaction to the servos' torque steps at each 10 ms command,
     which the encoders' difference quotients average out; below the crossover the
     kinematic value is consistent with the joints, above it the IMU is free of the encoder
     quantisation. Laterally the sole is narrow and the foot rolls on its edge, where the
     flat-foot constraint fails: there the IMU is the better witness;
   in 'imu' and 'complementary' the support-leg joint accelerations follow from the
   foot constraint, so that the foot stays still;
5. the RNEA's free-flyer rows are the external wrench that this motion needs: the contact
   wrench. Its moment about the floor point under the ankle gives the CoP,
   x = -n_y / f_z, y = n_x / f_z (sole plane z = 0);
6. optional: the CoP is clamped into the support polygon (the FSR contact points of the
   left foot, and of the right foot when forward kinematics puts them on the floor).
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from ..fmu_runtime.state_fields import StateReader, copied
from ..nao_description import aldebaran
from .filters import ButterworthLowPass, ConstantAccelerationTracker
from .kinematics import SUPPORT_LEG, NaoKinematics
from .support_polygon import clamp_to_polygon, convex_hull, inside_polygon

BASE_MOTIONS = ("complementary", "imu", "kinematic")
MIN_NORMAL_FORCE = 1.0          # N; below it the floor carries (next to) nothing
IMU_FRAME = "imu"


def cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a x b of two 3-vectors, as np.cross computes it, without its general-shape overhead
    (five per step on the hot path): in Python floats, the same IEEE products and differences."""
    a0, a1, a2 = a.tolist()
    b0, b1, b2 = b.tolist()
    return np.array((a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0))


# Near a singular pose the foot constraint's correction of the tracked accelerations grows as
# 1 / sigma_min (measured: about 0.2 / (sigma_min / sigma_max) rad/s2 with the leg straight).
# The kick corrects by at most 120 rad/s2 with sigma_min / sigma_max >= 0.016 (all four sets).
LEG_CORRECTION_LIMIT = 250.0      # rad/s2: beyond it the exact solution is not trusted
LEG_RCOND = 1e-3                  # singular values below this fraction of the largest are dropped


def support_leg_accelerations(leg: np.ndarray, demand: np.ndarray, measured: np.ndarray) -> np.ndarray:
    """The support leg's joint accelerations that keep the foot still: `leg` @ result = `demand`.

    `leg` (the foot's Jacobian in the leg's six joints) is singular at some legal poses, the
    straight knee first (hip, knee and ankle pitch axes parallel and in one plane): the
    constraint then fixes only five of the six accelerations, and near such a pose the exact
    solution amplifies the signals' inconsistency. That is a limit of the method, not of the
    robot: there the directions the constraint hardly determines keep the leg's own tracked
    (`measured`) accelerations, and the constraint corrects the rest (truncated least squares)."""
    try:
        solved = np.linalg.solve(leg, demand)
        if max(map(abs, (solved - measured).tolist())) <= LEG_CORRECTION_LIMIT:    # a list: cheaper at 6
            return solved
    except np.linalg.LinAlgError:
        pass
    correction, *_ = np.linalg.lstsq(leg, demand - leg @ measured, rcond=LEG_RCOND)
    return measured + correction


def contact_points(side: str) -> np.ndarray:
    """The sole's floor contact points of foot `side` in its ankle frame: the FSR spheres."""
    return np.array([(x, y, -aldebaran.FOOT_HEIGHT) for x, y in
                     (aldebaran.FSR_POSITIONS[side][n] for n in aldebaran.FSR_ORDER)])


class RigidBodyZmp:
    def __init__(self, kinematics: NaoKinematics, dt: float, *, jerk_psd: float, encoder_resolution: float,
                 base_motion: str = "complementary", crossover: float = 3.0, clamp: bool = True,
                 contact_height: float = 0.005) -> None:
        if base_motion not in BASE_MOTIONS:
            raise ValueError(f"rigid-body base_motion {base_motion!r} is not one of {list(BASE_MOTIONS)}")
        self.kinematics = kinematics
        self.dt = dt
        self.base_motion = base_motion
        self.clamp = clamp
        self.contact_height = contact_height
        self.tracker = ConstantAccelerationTracker(dt, jerk_psd, encoder_resolution)
        self.low_pass_kinematic = ButterworthLowPass(crossover, dt)
        self.low_pass_imu = ButterworthLowPass(crossover, dt)
        model = kinematics.model
        self.leg_v = np.array([model.joints[kinematics.joint_id[n]].idx_v for n in SUPPORT_LEG])
        coupled = aldebaran.COUPLED_JOINTS.items()          # follower: leader
        self.followers = np.array([model.joints[kinematics.joint_id[b]].idx_v for b, _ in coupled])
        self.leaders = np.array([model.joints[kinematics.joint_id[a]].idx_v for _, a in coupled])
        self._zero_nv = np.zeros(model.nv)
        imu = model.frames[kinematics.frame_id[IMU_FRAME]]
        if imu.parentJoint != model.getJointId("root"):
            raise ValueError("the IMU frame must be fixed to the torso (the free-flyer base)")
        # a copy: a proxy into the Pinocchio model crashes the interpreter's exit in a host
        # that is not Python (the ecos command line)
        self.imu_in_base = pin.SE3(imu.placement)
        self.gravity = model.gravity.linear.copy()
        self.previous_gyro = None
        self.left_contacts = contact_points("L")
        self.right_contacts = contact_points("R")
        self.unclamped = np.zeros(2)
        self.left_polygon = convex_hull(self.left_contacts[:, :2])
        self._left_vertices = [tuple(v) for v in self.left_polygon.tolist()]
        self.polygon = self.left_polygon

    def __call__(self, joint_angles: np.ndarray, acc: np.ndarray, gyro: np.ndarray) -> np.ndarray:
        """ZMP (x, y) in the ankle frame; `kinematics` must be placed at `joint_angles`."""
        kin = self.kinematics
        model, data, q = kin.model, kin.data, kin.q
        _, rates, accelerations = self.tracker(joint_angles)
        foot = pin.getFrameJacobian(model, data, kin.support_frame, pin.ReferenceFrame.LOCAL)
        joints = foot[:, 6:]
        # the foot's Jacobian in the free-flyer's six columns is the action matrix foot <- base:
        # its inverse is the action matrix base <- foot (no 6x6 solve)
        world_M_base = data.oMi[1]
        base_from_foot = world_M_base.actInv(data.oMf[kin.support_frame]).toActionMatrix()

        v = np.zeros(model.nv)
        v[kin.v_index] = rates
        v[:6] = base_from_foot @ -(joints @ v[6:])
        pin.forwardKinematics(model, data, q, v, self._zero_nv)
        drift = pin.getFrameAcceleration(model, data, kin.support_frame, pin.ReferenceFrame.LOCAL).vector

        a = np.zeros(model.nv)
        a[kin.v_index] = accelerations
        kinematic_base = base_from_foot @ -(drift + joints @ a[6:])
        gyro = self.imu_in_base.rotation @ np.asarray(gyro, dtype=float)
        if self.previous_gyro is None:
            self.previous_gyro = gyro
        angular_acceleration = (gyro - self.previous_gyro) / self.dt      # backward difference
        self.previous_gyro = gyro
        if self.base_motion == "kinematic":
            a[:6] = kinematic_base
        else:
            rotation = world_M_base.rotation                              # world <- base
            imu_linear = self._imu_base_linear(np.asarray(acc, dtype=float), v, angular_acceleration, rotation)
            if self.base_motion == "complementary":
                imu_linear = self._complementary(kinematic_base[:3], imu_linear, rotation)
            a[:3], a[3:6] = imu_linear, angular_acceleration
            measured_leg = a[self.leg_v]
            a[self.leg_v] = 0.0
            a[self.leg_v] = support_leg_accelerations(foot[:, self.leg_v], -(drift + foot @ a), measured_leg)
            a[self.followers] = a[self.leaders]

        tau = pin.rnea(model, data, q, v, a)
        rotation = world_M_base.rotation
        force = rotation @ tau[:3]
        moment = rotation @ tau[3:6] + cross(world_M_base.translation, force)
        if force[2] > MIN_NORMAL_FORCE:
            # moment about the world origin, the floor point under the ankle (ankle frame x, y)
            zmp = np.array([-moment[1] / force[2], moment[0] / force[2]])
        else:
            # the floor would have to pull (or carry nothing): no CoP; the CoM's projection
            zmp = kin.com()[:2]
        self.unclamped = zmp
        if self.clamp:
            zmp = self._clamped(zmp)
        return zmp

    def _clamped(self, zmp: np.ndarray) -> np.ndarray:
        """clamp_to_polygon(zmp, support_polygon()), the same result: a point inside the left sole's
        hull lies inside every support polygon (each contains it), so then the hull of both soles is
        left to be made when it is asked for (`polygon`)."""
        self._place_right_sole()
        if inside_polygon(zmp.tolist(), self._left_vertices):
            return zmp.copy()
        return clamp_to_polygon(zmp, self.polygon)

    def _complementary(self, kinematic: np.ndarray, imu: np.ndarray, rotation: np.ndarray) -> np.ndarray:
        """Sagittal (world x, z): kinematic below the crossover + IMU above; lateral (world y):
        IMU alone, because the foot rolls on the edges of its narrow sole, where the
        flat-foot constraint is wrong. `rotation`: world <- base."""
        blended = rotation @ (self.low_pass_kinematic(kinematic) + imu - self.low_pass_imu(imu))
        blended[1] = (rotation @ imu)[1]
        return rotation.T @ blended

    def _imu_base_linear(self, acc: np.ndarray, v: np.ndarray, angular_acceleration: np.ndarray,
                         rotation: np.ndarray) -> np.ndarray:
        """Pinocchio's base linear acceleration (d/dt of the base-frame velocity) from the
        accelerometer's specific force f = R^T (a_imu - g); `rotation`: world <- base."""
        r = self.imu_in_base.translation
        omega = v[3:6]
        imu_point = self.imu_in_base.rotation @ acc + rotation.T @ self.gravity
        base_origin = imu_point - cross(angular_acceleration, r) - cross(omega, cross(omega, r))
        return base_origin - cross(omega, v[:3])

    def support_polygon(self) -> np.ndarray:
        """Hull of the left sole's contact points and, when on the floor, the right sole's
        (kinematics placed at the current angles)."""
        self._place_right_sole()
        return self.polygon

    def _place_right_sole(self) -> None:
        """The right sole's contact points at the current placement: the polygon's points."""
        right = self.kinematics.frame("RFoot")
        points = right.rotation @ self.right_contacts.T
        points = points.T + right.translation
        if points[:, 2].min() < self.contact_height:
            self._polygon, self._right_sole = None, points[:, :2]     # the hull when asked for
        else:
            self._polygon, self._right_sole = self.left_polygon, None  # the left sole alone: always the same

    @property
    def polygon(self) -> np.ndarray:
        """The last support polygon (counter-clockwise vertices)."""
        if self._polygon is None:
            self._polygon = convex_hull(np.vstack((self.left_contacts[:, :2], self._right_sole)))
        return self._polygon

    @polygon.setter
    def polygon(self, vertices: np.ndarray) -> None:
        self._polygon, self._right_sole = vertices, None

    # --- state (the core protocol's get_state/set_state, via TorqueModel) ----------------------
    STATE_KEYS = ("tracker", "low_pass_kinematic", "low_pass_imu", "previous_gyro", "unclamped", "polygon")

    def get_state(self) -> dict:
        """The filters' memories and the last step's diagnostics; the kinematics is scratch space,
        placed anew at every step."""
        return {"tracker": self.tracker.get_state(), "low_pass_kinematic": self.low_pass_kinematic.get_state(),
                "low_pass_imu": self.low_pass_imu.get_state(), "previous_gyro": copied(self.previous_gyro),
                "unclamped": self.unclamped.copy(), "polygon": self.polygon.copy()}

    def prepare_state(self, fields: StateReader):
        installers = [
            self.tracker.prepare_state(fields.section("tracker", self.tracker.STATE_KEYS), len(self.kinematics.v_index)),
            self.low_pass_kinematic.prepare_state(fields.section("low_pass_kinematic", ButterworthLowPass.STATE_KEYS),
                                                  (3,)),
            self.low_pass_imu.prepare_state(fields.section("low_pass_imu", ButterworthLowPass.STATE_KEYS), (3,)),
        ]
        previous_gyro = fields.memory("previous_gyro", (3,))
        unclamped = fields.array("unclamped", (2,), finite=True)
        polygon = fields.array("polygon", (None, 2), finite=True)

        def install() -> None:
            for done in installers:
                done()
            self.previous_gyro, self.unclamped, self.polygon = previous_gyro, unclamped, polygon

        return install
