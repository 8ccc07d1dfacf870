"""The thesis' robot-specific dynamic model (chapter 4): moments about the support ankle's y axis.

Implemented as the thesis states it, with its simplifications (4.2.1): y-axis rotations
only, arm abduction and leg abduction neglected, products of inertia zero, head rigid.
Signs are the thesis': the d'Alembert moments enter as -(I * angular acceleration)
(4.11, 4.12), the static moment as the ground's moment -x m g (4.32); see README.md,
"Signs", for what that means physically. Inertias are the A.2 values about each part's
CoM in the part's axes (`aldebaran.part_inertial`).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from functools import cache

from ..nao_description import aldebaran

ARM_PARTS = ("Shoulder", "Biceps", "Elbow", "Forearm", "Hand")
LEG_PARTS = ("Thigh", "Tibia", "Ankle", "Foot")
_ALPHA_KEYS = tuple(f"alpha.{p}" for p in ARM_PARTS)            # the sums of 4.20 and 4.30
_THETA_KEYS = tuple(f"theta.{p}" for p in LEG_PARTS)
_PHI_KEYS = tuple(f"phi.{p}" for p in ("Tibia", "Ankle", "Foot"))


# --- mechanics (4.1) ---------------------------------------------------------------------------
def steiner(inertia_about_com: float, mass: float, distance: float) -> float:
    """I_A = I_S + m r^2, r perpendicular to the axis (eq. 4.1)."""
    return inertia_about_com + mass * distance * distance


def rotated_yy(i_yy: float, i_zz: float, angle: float) -> float:
    """I'_yy of a part turned by `angle` about its own x axis (eq. 4.8)."""
    return i_yy * math.cos(angle) ** 2 + i_zz * math.sin(angle) ** 2


def solid_sphere_inertia(mass: float, radius: float) -> float:
    """2/5 m R^2 about any axis through the centre (eq. 4.9)."""
    return 0.4 * mass * radius * radius


def dalembert_moment(inertia: float, angular_acceleration: float) -> float:
    """The d'Alembert moment -I * angular acceleration (eqs. 4.11, 4.12)."""
    return -inertia * angular_acceleration


@cache            # the A.2 constants: read once, not every 10 ms
def _yy_zz(body: str) -> tuple[float, float]:
    ixx, iyy, izz, *_ = aldebaran.part_inertial(body).inertia
    return iyy, izz


@cache
def _mass(body: str) -> float:
    return aldebaran.part_inertial(body).mass


@cache
def _parts(side: str, names: tuple[str, ...]) -> tuple[tuple[float, float, float], ...]:
    """(I_yy, I_zz, m) of each part of `names` on `side`: the A.2 values, looked up once."""
    return tuple((*_yy_zz(side + name), _mass(side + name)) for name in names)


# --- arms (4.2.2) --------------------------------------------------------------------------
def arm_inertias(side: str, r: Mapping[str, float], gamma: float, delta: float) -> dict[str, float]:
    """Eqs. 4.13-4.19 for the arm of `side` ('L'/'R').

    r: BodyPartCom distances ('Shoulder-Shoulder', ..., 'Elbow-Hand'); gamma = ElbowYaw,
    delta = WristYaw (rad). Keys 'alpha.<Part>' (shoulder rotation) and 'beta.<Part>'
    (elbow rotation), kg m^2.
    """
    shoulder, biceps, elbow, forearm, hand = _parts(side, ARM_PARTS)
    return {
        "alpha.Shoulder": steiner(shoulder[0], shoulder[2], r["Shoulder-Shoulder"]),              # 4.13
        "alpha.Biceps": steiner(biceps[0], biceps[2], r["Shoulder-Biceps"]),                      # 4.14
        "alpha.Elbow": steiner(rotated_yy(elbow[0], elbow[1], gamma), elbow[2], r["Shoulder-Elbow"]),   # 4.15
        "alpha.Forearm": steiner(rotated_yy(forearm[0], forearm[1], gamma), forearm[2],
                                 r["Shoulder-Forearm"]),                                          # 4.16
        "alpha.Hand": steiner(rotated_yy(hand[0], hand[1], gamma + delta), hand[2], r["Shoulder-Hand"]),  # 4.17
        "beta.Forearm": forearm[1],                 # 4.18 as printed: I_zz, no Steiner term (README)
        "beta.Hand": steiner(rotated_yy(hand[0], hand[1], delta), hand[2], r["Elbow-Hand"]),      # 4.19
    }


def arm_moment(inertias: Mapping[str, float], alpha_dd: float, beta_dd: float, phi: float, beta: float) -> float:
    """M_y,Arm (eq. 4.20): alpha = ShoulderPitch, beta = ElbowRoll, phi = ShoulderRoll; sin(beta) as printed
    (the ElbowRoll axis' y component is -cos(phi) sin(ElbowYaw): README, "Noticed in the equations")."""
    i_alpha = sum(map(inertias.__getitem__, _ALPHA_KEYS))
    i_beta = inertias["beta.Forearm"] + inertias["beta.Hand"]
    return i_alpha * -alpha_dd + i_beta * -beta_dd * math.cos(phi) * math.sin(beta)


# --- kicking leg (4.2.3) -------------------------------------------------------------------
def leg_inertias(side: str, r: Mapping[str, float]) -> dict[str, float]:
    """Eqs. 4.21-4.29 for the leg of `side`: keys 'theta.<Part>' (hip), 'phi.<Part>' (knee),
    'psi.<Part>' (ankle), kg m^2. r: BodyPartCom distances ('Hip-Thigh', ..., 'Knee-Foot')."""
    (thigh, _, m_thigh), (tibia, _, m_tibia), (ankle, _, m_ankle), (foot, _, m_foot) = _parts(side, LEG_PARTS)
    return {
        "theta.Thigh": steiner(thigh, m_thigh, r["Hip-Thigh"]),      # 4.21
        "theta.Tibia": steiner(tibia, m_tibia, r["Hip-Tibia"]),      # 4.22
        "theta.Ankle": steiner(ankle, m_ankle, r["Hip-Ankle"]),      # 4.23
        "theta.Foot": steiner(foot, m_foot, r["Hip-Foot"]),          # 4.24
        "phi.Tibia": tibia,                                          # 4.25
        "phi.Ankle": steiner(ankle, m_ankle, r["Knee-Ankle"]),       # 4.26
        "phi.Foot": steiner(foot, m_foot, r["Knee-Foot"]),           # 4.27
        "psi.Ankle": ankle,                                          # 4.28
        "psi.Foot": foot,                                            # 4.29
    }


def leg_moment(inertias: Mapping[str, float], theta_dd: float, phi_dd: float, psi_dd: float) -> float:
    """M_y,Leg (eq. 4.30): theta = HipPitch, phi = KneePitch, psi = AnklePitch of the kicking leg."""
    i_theta = sum(map(inertias.__getitem__, _THETA_KEYS))
    i_phi = sum(map(inertias.__getitem__, _PHI_KEYS))
    i_psi = inertias["psi.Ankle"] + inertias["psi.Foot"]
    return i_theta * -theta_dd + i_phi * -phi_dd + i_psi * -psi_dd


# --- body, static, total, ZMP ----------------------------------------------------------------
def body_moment(mass: float, x_dd: float, z_dd: float, x_com: float, z_com: float) -> float:
    """M_y,Body = -m x_dd z_S - m z_dd x_S (eq. 4.31), accelerometer orientation ignored. As printed;
    the ground's moment would have +m z x_dd, while the z_dd x term's sign is right (README, "Signs")."""
    return -mass * x_dd * z_com - mass * z_dd * x_com


def static_moment(x_com: float, mass: float, g: float = aldebaran.G) -> float:
    """M_y,stat = -x_{CoM-Foot} m g (eq. 4.32), m = 4.78 kg in the thesis."""
    return -x_com * mass * g


def total_moment(arm_left: float, arm_right: float, leg: float, body: float, static: float) -> float:
    """M = M_LArm + M_RArm + M_Leg + M_Body + M_stat (section 4.5, "4.5" in THESIS.md)."""
    return arm_left + arm_right + leg + body + static


def model_zmp(total: float, mass: float, g: float = aldebaran.G) -> float:
    """ZMP = -M / (m_NAO g) (eq. 5.1), m_NAO = 5.08 kg."""
    return -total / (mass * g)


# --- the model corrected (parameter model = "corrected"; README.md, "The model corrected") ----------
# The four slips of the print fixed, each against the geometry or the mechanics: sin(gamma) for
# sin(beta) in 4.20, the Steiner terms 4.18, 4.25, 4.28 and 4.29 leave out, and the sign of 4.31's
# x_dd z term. Everything else as printed (simplifications of 4.2.1 included).
def corrected_arm_inertias(side: str, r: Mapping[str, float], gamma: float, delta: float) -> dict[str, float]:
    """Eqs. 4.13-4.19 with 4.18's Steiner term: I^beta_Forearm = I^S_zz + m r^2_{S,Elbow-Forearm}."""
    inertias = arm_inertias(side, r, gamma, delta)
    inertias["beta.Forearm"] = steiner(inertias["beta.Forearm"], _mass(side + "Forearm"), r["Elbow-Forearm"])
    return inertias


def elbow_axis_y(phi: float, gamma: float) -> float:
    """The y component of the ElbowRoll axis (unit), ShoulderRoll phi, ElbowYaw gamma: -cos(phi) sin(gamma)."""
    return -math.cos(phi) * math.sin(gamma)


def corrected_arm_moment(inertias: Mapping[str, float], alpha_dd: float, beta_dd: float, phi: float,
                         gamma: float) -> float:
    """4.20 with the elbow's d'Alembert moment projected on y by the ElbowRoll axis' y component."""
    i_alpha = sum(map(inertias.__getitem__, _ALPHA_KEYS))
    i_beta = inertias["beta.Forearm"] + inertias["beta.Hand"]
    return i_alpha * -alpha_dd + i_beta * -beta_dd * elbow_axis_y(phi, gamma)


def corrected_leg_inertias(side: str, r: Mapping[str, float]) -> dict[str, float]:
    """Eqs. 4.21-4.29 with the Steiner terms of 4.25 (knee axis to the tibia's CoM), 4.28 and 4.29
    (ankle axis to the ankle's and the foot's CoMs)."""
    inertias = leg_inertias(side, r)
    inertias["phi.Tibia"] = steiner(inertias["phi.Tibia"], _mass(side + "Tibia"), r["Knee-Tibia"])
    inertias["psi.Ankle"] = steiner(inertias["psi.Ankle"], _mass(side + "Ankle"), r["Ankle-Ankle"])
    inertias["psi.Foot"] = steiner(inertias["psi.Foot"], _mass(side + "Foot"), r["Ankle-Foot"])
    return inertias


def corrected_body_moment(mass: float, x_dd: float, z_dd: float, x_com: float, z_com: float) -> float:
    """4.31 with the ground's sign of the x_dd term: M = m x_dd z - m z_dd x (a point mass's dL/dt)."""
    return mass * x_dd * z_com - mass * z_dd * x_com
