"""BodyPartCom (thesis 5.1.5): perpendicular distances from rotation axes to part CoMs.

r_{S,a-b} is the distance, measured perpendicular to axis a, from the axis to the CoM of
part b (4.1). The thesis' axes are the shoulder (ShoulderPitch), elbow (ElbowRoll), hip
(HipPitch) and knee (KneePitch) axes; the CoMs come from forward kinematics of the
measured angles and the A.2 table.
"""

from __future__ import annotations

import numpy as np

from ..nao_description import aldebaran
from .kinematics import NaoKinematics

AXIS_JOINTS = {"Shoulder": "ShoulderPitch", "Elbow": "ElbowRoll", "Hip": "HipPitch", "Knee": "KneePitch",
               "Ankle": "AnklePitch"}
# the pairs (axis, part) eqs. 4.13-4.19 (arm) and 4.21-4.27 (leg) need
ARM_PAIRS = (("Shoulder", "Shoulder"), ("Shoulder", "Biceps"), ("Shoulder", "Elbow"), ("Shoulder", "Forearm"),
             ("Shoulder", "Hand"), ("Elbow", "Hand"))
LEG_PAIRS = (("Hip", "Thigh"), ("Hip", "Tibia"), ("Hip", "Ankle"), ("Hip", "Foot"), ("Knee", "Ankle"),
             ("Knee", "Foot"))
# the Steiner terms the corrected model adds (4.18, 4.25, 4.28, 4.29), computed only for it
CORRECTION_PAIRS = {"arm": (("Elbow", "Forearm"),), "leg": (("Knee", "Tibia"), ("Ankle", "Ankle"), ("Ankle", "Foot"))}


def perpendicular_distance(axis_point: np.ndarray, axis_direction: np.ndarray, point: np.ndarray) -> float:
    """Distance from `point` to the line through axis_point along axis_direction."""
    u = axis_direction / np.linalg.norm(axis_direction)
    offset = np.asarray(point, dtype=float) - axis_point
    return float(np.linalg.norm(offset - (offset @ u) * u))


class BodyPartCom:
    """The distances r_{S,axis-part} of one side ('L' or 'R') at the current pose."""

    def __init__(self, kinematics: NaoKinematics) -> None:
        self.kinematics = kinematics
        self._pairs = {(side, limb): _PairSet(kinematics, side, pairs)
                       for side in "LR" for limb, pairs in (("arm", ARM_PAIRS), ("leg", LEG_PAIRS))}
        self._extra = {(side, limb): _PairSet(kinematics, side, pairs)
                       for side in "LR" for limb, pairs in CORRECTION_PAIRS.items()}

    def distance(self, side: str, axis: str, part: str) -> float:
        point, direction = self.kinematics.joint_axis(side + AXIS_JOINTS[axis])
        return perpendicular_distance(point, direction, self.kinematics.part_com(side + part))

    def arm(self, side: str) -> dict[str, float]:
        """{'Shoulder-Hand': r_{S,Shoulder-Hand}, ...} for eqs. 4.13-4.19."""
        return self._pairs[side, "arm"].distances()

    def leg(self, side: str) -> dict[str, float]:
        """{'Hip-Thigh': r_{S,Hip-Thigh}, ...} for eqs. 4.21-4.27."""
        return self._pairs[side, "leg"].distances()

    def corrections(self, side: str, limb: str) -> dict[str, float]:
        """The distances of CORRECTION_PAIRS[limb] ('Elbow-Forearm', 'Knee-Tibia', 'Ankle-Ankle', 'Ankle-Foot')."""
        return self._extra[side, limb].distances()


class _PairSet:
    """perpendicular_distance for several (axis, part) pairs at once: each axis and each part
    CoM is read from Pinocchio once, the distances are one array operation (the torque
    model's hot path: 18 distances every 10 ms)."""

    def __init__(self, kinematics: NaoKinematics, side: str, pairs) -> None:
        self.kinematics = kinematics
        self.keys = [f"{a}-{p}" for a, p in pairs]
        axes = list(dict.fromkeys(a for a, _ in pairs))
        parts = list(dict.fromkeys(p for _, p in pairs))
        self.axis_joints = [side + AXIS_JOINTS[a] for a in axes]
        self.part_frames = [kinematics.frame_id[side + p] for p in parts]
        self.part_coms = np.array([aldebaran.part_inertial(side + p).com for p in parts])   # own frames
        self.axis_of = np.array([axes.index(a) for a, _ in pairs])
        self.part_of = np.array([parts.index(p) for _, p in pairs])

    def distances(self) -> dict[str, float]:
        k = self.kinematics
        axes = [k.joint_axis(j) for j in self.axis_joints]
        points = np.array([p for p, _ in axes])[self.axis_of]
        directions = np.array([d for _, d in axes])[self.axis_of]
        directions /= np.linalg.norm(directions, axis=1, keepdims=True)
        placements = [k.data.oMf[f] for f in self.part_frames]
        coms = np.array([m.rotation @ c + m.translation for m, c in zip(placements, self.part_coms)])
        offsets = coms[self.part_of] - points
        along = np.einsum("ij,ij->i", offsets, directions)
        perpendicular = offsets - along[:, None] * directions
        return dict(zip(self.keys, np.sqrt(np.einsum("ij,ij->i", perpendicular, perpendicular)).tolist()))
