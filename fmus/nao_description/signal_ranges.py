"""The ranges of the NAO's sensor signals and of the ZMP estimates made from them.

One place for both ends of each connection: the plant bounds its sensor parameters and
declares (and keeps) these ranges on its outputs; the torque model declares the same ranges on
its inputs, and its ZMP estimates the range the PID's input accepts. So an FMU input accepts
whatever the output wired to it can give, under any legal parameters (a test checks every
connection of the SSDs against the built FMUs' model descriptions).
"""

from __future__ import annotations

import math

from . import aldebaran
from .robot import JOINT_LIMITS

# Accelerometer and gyroscope: the plant clips each axis to its sensor.acc_range /
# sensor.gyro_range after offset and noise; these are those parameters' maxima, the widest
# ranges of MEMS sensors (the NAO's: 2 g and 500 deg/s, thesis 2.1.1).
ACC_RANGE_MAX = 16.0 * aldebaran.G                 # m/s2
GYRO_RANGE_MAX = math.radians(2000.0)              # rad/s

# FSRs (kg, as NAOqi reports them): force clipped to 0..25 N, then the offset and the noise.
FSR_OFFSET_LIMIT = 1.0                             # kg: |sensor.fsr_offset| (the full scale is 2.55 kg)
FSR_NOISE_MAX = 0.5                                # kg: sensor.fsr_noise, a standard deviation
FSR_NOISE_CLIP = 5.0                               # the noise is Gaussian truncated at this many deviations

# Encoders: MuJoCo's joint limits are soft, so an impact can push a joint past its range.
# Measured: up to 0.21 rad (a wrist yaw) in 48 violent runs of the plant (bang-bang and
# random targets between the limits, falls; physics timesteps 1 to 10 ms), 0.1 rad and less
# for the leg joints (tests/nao_plant/test_core.py keeps a run of them below ENCODER_OVERSHOOT).
# Quantisation to the encoder resolution (at most 0.1 rad) adds up to half of it.
ENCODER_OVERSHOOT = 0.45                           # rad past a limit the physics may take a joint
ENCODER_MARGIN = ENCODER_OVERSHOOT + 0.05          # rad past a limit an encoder may read

# ZMP estimates (torque_model's zmp.*, the PID's input): x and y in the support-ankle frame.
# The NAO's sole is 16 cm long; a violent fall of the plant gives estimates up to 1.5 m (the
# cart-table ZMP; the thesis model's 0.6 m). Farther is no robot's ZMP: the torque model then
# refuses the step.
ZMP_ESTIMATE_LIMIT = 10.0                          # m
# The CoM from the measured angles (torque_model's com.x, com.z, the balance controller's input):
# a weighted mean of the links' positions with the support foot flat, within the robot's size
# (0.6 m from the ankle) of the ankle.
COM_LIMIT = 1.0                                    # m


def encoder_range(joint: str) -> tuple[float, float]:
    """rad: what the encoder of `joint` can read (its range widened by ENCODER_MARGIN)."""
    lower, upper = JOINT_LIMITS[joint]
    return lower - ENCODER_MARGIN, upper + ENCODER_MARGIN


def acc_range() -> tuple[float, float]:
    return -ACC_RANGE_MAX, ACC_RANGE_MAX


def gyro_range() -> tuple[float, float]:
    return -GYRO_RANGE_MAX, GYRO_RANGE_MAX


def fsr_range() -> tuple[float, float]:
    """kg: an FSR reading with any legal offset and noise (a dropout reads 0 kg)."""
    noise = FSR_NOISE_CLIP * FSR_NOISE_MAX
    return -FSR_OFFSET_LIMIT - noise, aldebaran.FSR_RANGE_N / aldebaran.G + FSR_OFFSET_LIMIT + noise


def zmp_range() -> tuple[float, float]:
    return -ZMP_ESTIMATE_LIMIT, ZMP_ESTIMATE_LIMIT


def com_range() -> tuple[float, float]:
    return -COM_LIMIT, COM_LIMIT
