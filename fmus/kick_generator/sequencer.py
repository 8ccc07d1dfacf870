"""The phase sequence of the kick (5.1.7): key poses and the minimum-jerk segments between them.

A key pose is Cartesian for the legs (torso and kicking ankle in the support-ankle frame,
both feet flat, torso upright) and joint-space for the upper body (arms, head). Each
segment blends one key pose into the next with the minimum-jerk profile over a whole
number of 10 ms cycles; holds are segments between equal poses.

    phase 0 stand      hold kick-ready
    phase 1 balance    torso over the support ankle (CoM iteration), kicking arm bent; hold
    phase 2 wind-up    lift the kicking foot; swing it back; hold
    phase 3 kick       foot forward to kick_reach in kick_duration
    phase 4 recover    follow through; foot back over its start; foot down; torso and arms back
    phase 5 done       hold kick-ready
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import IntEnum

import numpy as np

from ..nao_description import robot
from ..nao_description.poses import KICK_READY
from .balance import BalanceResult, shift_com_over_support
from .leg_ik import LEG_JOINTS, StanceIK
from .parameters import CYCLE, KickParameters
from .trajectories import min_jerk


class Phase(IntEnum):
    STAND = 0
    BALANCE = 1
    WINDUP = 2
    KICK = 3
    RECOVER = 4
    DONE = 5


LEG_JOINT_NAMES = frozenset(side + j for side in "LR" for j in (*LEG_JOINTS, "HipYawPitch"))
UPPER_BODY_JOINTS = tuple(n for n in robot.JOINT_NAMES if n not in LEG_JOINT_NAMES)


@dataclass(frozen=True)
class KeyPose:
    torso: np.ndarray                    # torso origin in the support-ankle frame (m)
    swing_foot: np.ndarray               # kicking ankle in the support-ankle frame (m)
    upper_body: dict[str, float]         # arm and head joint angles (rad)

    def blend(self, other: "KeyPose", s: float) -> "KeyPose":
        return KeyPose(self.torso + (other.torso - self.torso) * s,
                       self.swing_foot + (other.swing_foot - self.swing_foot) * s,
                       {n: v + (other.upper_body[n] - v) * s for n, v in self.upper_body.items()})


# The parameters that place each segment's end pose (named in IK errors).
POSE_PARAMETERS = {
    "balance shift": ("com_target_x", "com_target_y", "kick_arm_shoulder_roll", "kick_arm_elbow_yaw",
                      "kick_arm_elbow_roll", "support_arm_pitch"),
    "lift": ("lift_height",), "wind-up": ("lift_height", "windup_distance"),
    "kick": ("lift_height", "kick_reach"), "retract": ("lift_height",),
}


@dataclass(frozen=True)
class Segment:
    name: str
    phase: Phase
    start_tick: int
    ticks: int
    start: KeyPose
    end: KeyPose

    @property
    def end_tick(self) -> int:
        return self.start_tick + self.ticks

    def describe(self, tick: int) -> str:
        """For error messages: "phase 3 kick, segment 'kick' (set by lift_height, kick_reach), t = 2.80 s"."""
        params = POSE_PARAMETERS.get(self.name)
        set_by = f" (set by {', '.join(params)})" if params else ""
        return (f"phase {int(self.phase)} {self.phase.name.lower()}, segment {self.name!r}{set_by}, "
                f"t = {tick * CYCLE:.2f} s")

    def at(self, tick: int) -> KeyPose:
        return self.start.blend(self.end, min_jerk((tick - self.start_tick) / self.ticks) if self.ticks else 1.0)


@dataclass(frozen=True)
class MotionPlan:
    segments: tuple[Segment, ...]
    balance: BalanceResult
    lift_tick: int            # first cycle of the lift (t_lift = lift_tick * CYCLE)
    kick_tick: int            # first cycle of phase 3
    control_ticks: int
    final: KeyPose            # held in phase 5

    @property
    def end_tick(self) -> int:
        """First cycle of phase 5."""
        return self.segments[-1].end_tick

    def segment_at(self, tick: int) -> Segment | None:
        for segment in self.segments:
            if segment.start_tick <= tick < segment.end_tick:
                return segment
        return None

    def phase_at(self, tick: int) -> Phase:
        segment = self.segment_at(tick)
        return Phase.DONE if segment is None else segment.phase

    def pose_at(self, tick: int) -> KeyPose:
        segment = self.segment_at(tick)
        return self.final if segment is None else segment.at(tick)

    def phase_ticks(self) -> dict[Phase, tuple[int, int]]:
        """{phase: (first cycle, first cycle after)} for phases 0-4."""
        spans: dict[Phase, tuple[int, int]] = {}
        for s in self.segments:
            first, _ = spans.get(s.phase, (s.start_tick, s.end_tick))
            spans[s.phase] = (first, s.end_tick)
        return spans


def plan_kick(parameters: KickParameters, stance: StanceIK) -> MotionPlan:
    """The key poses (with the balance shift) and the segment timeline of one kick."""
    p = parameters
    ready_upper = {n: KICK_READY[n] for n in UPPER_BODY_JOINTS}
    torso0, foot0 = stance.start_stance(KICK_READY)
    ready = KeyPose(torso0, foot0, ready_upper)

    balanced_upper = dict(ready_upper, LShoulderPitch=p.support_arm_pitch, RShoulderRoll=p.kick_arm_shoulder_roll,
                          RElbowYaw=p.kick_arm_elbow_yaw, RElbowRoll=p.kick_arm_elbow_roll)
    balance = shift_com_over_support(stance, torso0, foot0, balanced_upper, (p.com_target_x, p.com_target_y),
                                     p.com_tolerance, p.com_max_iterations,
                                     label=f"balance shift (set by {', '.join(POSE_PARAMETERS['balance shift'])})")
    balanced = KeyPose(balance.torso, foot0, balanced_upper)
    lifted = KeyPose(balance.torso, foot0 + (0.0, 0.0, p.lift_height), balanced.upper_body)
    wound_up = KeyPose(balance.torso, foot0 + (-p.windup_distance, 0.0, p.lift_height), balanced.upper_body)
    kicked = KeyPose(balance.torso, foot0 + (p.kick_reach, 0.0, p.lift_height), balanced.upper_body)

    steps = [  # (name, phase, duration parameter, from, to)
        ("stand", Phase.STAND, "stand_duration", ready, ready),
        ("balance shift", Phase.BALANCE, "balance_duration", ready, balanced),
        ("balance hold", Phase.BALANCE, "balance_hold", balanced, balanced),
        ("lift", Phase.WINDUP, "lift_duration", balanced, lifted),
        ("wind-up", Phase.WINDUP, "windup_duration", lifted, wound_up),
        ("wind-up hold", Phase.WINDUP, "windup_hold", wound_up, wound_up),
        ("kick", Phase.KICK, "kick_duration", wound_up, kicked),
        ("follow-through", Phase.RECOVER, "follow_through", kicked, kicked),
        ("retract", Phase.RECOVER, "retract_duration", kicked, lifted),
        ("lower", Phase.RECOVER, "lower_duration", lifted, balanced),
        ("unshift", Phase.RECOVER, "unshift_duration", balanced, ready),
    ]
    segments, tick = [], 0
    for name, phase, duration, start, end in steps:
        ticks = p.ticks(duration)
        if ticks:
            segments.append(Segment(name, phase, tick, ticks, start, end))
        tick += ticks
    by_name = {s.name: s for s in segments}
    return MotionPlan(tuple(segments), balance, by_name["lift"].start_tick, by_name["kick"].start_tick,
                      p.ticks("control_duration"), ready)
