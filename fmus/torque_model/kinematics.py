"""Forward kinematics of the measured pose with Pinocchio, left (support) foot flat on the floor.

The thesis places everything in the support-ankle frame (the frame of body LFoot, origin
on the ankle axes, 45.19 mm above the sole). Here the robot's free-flyer base is placed so
that this frame is the world frame lifted by FOOT_HEIGHT: the sole plane is z = 0 and
ankle-frame coordinates are world coordinates minus (0, 0, FOOT_HEIGHT). Angles and
distances (BodyPartCom) do not depend on the placement; the rigid-body ZMP does.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pinocchio as pin

from ..nao_description import aldebaran, robot

SUPPORT_FOOT = "LFoot"
# the bodies of the A.2 table (aldebaran.part_inertial's names)
PARTS = aldebaran.CENTRAL_PARTS + tuple(side + part for side in "LR" for part in aldebaran.SIDE_PARTS)
SUPPORT_LEG = ("LHipYawPitch", "LHipRoll", "LHipPitch", "LKneePitch", "LAnklePitch", "LAnkleRoll")


class NaoKinematics:
    """The shared NAO model (robot.load_pinocchio) at the measured joint angles.

    `description_dir`: where nao.xml is, if not beside robot.py (an FMU instance's own copy).
    """

    def __init__(self, description_dir: Path | None = None) -> None:
        self.description_dir = description_dir
        self.model = model = robot.load_pinocchio(description_dir)
        self.com_frame = self._add_com_frames(model)
        self.data = model.createData()
        self.joint_id = {name: model.getJointId(name) for name in robot.JOINT_NAMES}
        self.q_index = np.array([model.joints[self.joint_id[n]].idx_q for n in robot.JOINT_NAMES])
        self.v_index = np.array([model.joints[self.joint_id[n]].idx_v for n in robot.JOINT_NAMES])
        self.frame_id = {f.name: i for i, f in enumerate(model.frames)}
        self.support_frame = self.frame_id[SUPPORT_FOOT]
        self.world_M_ankle = pin.SE3(np.eye(3), np.array([0.0, 0.0, aldebaran.FOOT_HEIGHT]))
        self._ankle_origin = self.world_M_ankle.translation.copy()
        # each joint's axis in its own frame (the angular part of its motion subspace)
        q0 = pin.neutral(model)
        self._neutral = q0.copy()
        pin.computeJointJacobians(model, self.data, q0)
        self._axis_local = {}
        for name, j in self.joint_id.items():
            column = pin.getJointJacobian(model, self.data, j, pin.ReferenceFrame.LOCAL)[3:6, model.joints[j].idx_v]
            self._axis_local[name] = column / np.linalg.norm(column)
        self.q = q0.copy()
        self.placement = object()      # a new token at every place(): what caches of derived values compare
        self.place(np.array([robot.keyframe_pose("stand")[n] for n in robot.JOINT_NAMES]))

    @staticmethod
    def _add_com_frames(model: pin.Model) -> dict[str, int]:
        """A frame at each part's CoM (A.2 table, in the part's own frame), named '<part>_com', so that
        Pinocchio places them with the other frames; {part: frame id}."""
        # what the new frames need, copied first: model.frames[i] is a view into a vector that
        # addFrame reallocates (a view kept across addFrame would read freed memory)
        bodies = [(f.name, f.parentJoint, f.parentFrame, pin.SE3(f.placement)) for f in model.frames
                  if f.type == pin.FrameType.BODY and f.name in PARTS]
        frames = {}
        for name, joint, parent, placement in bodies:
            com = pin.SE3(np.eye(3), np.array(aldebaran.part_inertial(name).com))
            frames[name] = model.addFrame(pin.Frame(f"{name}_com", joint, parent, placement * com,
                                                    pin.FrameType.OP_FRAME),
                                          append_inertia=False)    # a marker: no mass moves
        return frames

    # the model is the shared MJCF and the data scratch space: a state (FMU rollback, copies)
    # needs only the configuration; the model is rebuilt from the file
    def __getstate__(self) -> dict:
        return {"q": self.q.copy(), "description_dir": self.description_dir}

    def __setstate__(self, state: dict) -> None:
        self.__init__(state["description_dir"])
        self.q = state["q"]
        self.placement = object()
        pin.computeJointJacobians(self.model, self.data, self.q)
        pin.updateFramePlacements(self.model, self.data)
        pin.centerOfMass(self.model, self.data, self.q, False)

    def configuration(self, joint_angles: np.ndarray) -> np.ndarray:
        """Pinocchio configuration: the joint angles, base placed with the support foot flat."""
        model, data = self.model, self.data
        q = self._neutral.copy()
        q[self.q_index] = joint_angles
        pin.forwardKinematics(model, data, q)                # base at the origin
        world_M_base = self.world_M_ankle * pin.updateFramePlacement(model, data, self.support_frame).inverse()
        q[0:7] = pin.SE3ToXYZQUAT(world_M_base)
        return q

    def place(self, joint_angles: np.ndarray) -> None:
        """Forward kinematics, frames, joint Jacobians and the CoM at the measured angles."""
        self.q = q = self.configuration(joint_angles)
        self.placement = object()
        model, data = self.model, self.data
        pin.computeJointJacobians(model, data, q)            # also the joint placements
        pin.updateFramePlacements(model, data)
        pin.centerOfMass(model, data, pin.KinematicLevel.POSITION, False)   # from those placements

    # --- what the thesis' modules read (after place) -----------------------------------------
    def to_ankle(self, world_point: np.ndarray) -> np.ndarray:
        return world_point - self.world_M_ankle.translation

    def com(self) -> np.ndarray:
        """Whole-body CoM in the support-ankle frame (the Com module)."""
        return self.data.com[0] - self._ankle_origin

    def part_com(self, body: str) -> np.ndarray:
        """CoM of one part (A.2 table, its own frame) in world coordinates."""
        return self.data.oMf[self.com_frame[body]].translation.copy()

    def joint_axis(self, joint: str) -> tuple[np.ndarray, np.ndarray]:
        """(a point on the joint's rotation axis, its unit direction), world coordinates."""
        placement = self.data.oMi[self.joint_id[joint]]
        return placement.translation.copy(), placement.rotation @ self._axis_local[joint]

    def axis_local(self, joint: str) -> np.ndarray:
        """The unit rotation axis of `joint` in its own frame."""
        return self._axis_local[joint]

    def frame(self, name: str) -> pin.SE3:
        return self.data.oMf[self.frame_id[name]]
