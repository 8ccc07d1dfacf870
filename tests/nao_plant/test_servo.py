"""The servo model in MuJoCo's actuator dynamics equals the rate limiter it replaced, bit for bit.

The reference is the plant's former servo, written out here independently: `position` actuators
(force = kp (ctrl - q), clamped at the stall torque) whose target ctrl a Python loop moves towards
q_ref by at most speed limit x dt before every physics step, built from the same scene with
MjSpec. The plant integrates the target as an activation instead (integrator dynamics, the clamp
narrowed to [target, q_ref], actearly) and steps 10 ms in one mj_step call.
"""

import mujoco
import numpy as np
import pytest

from fmus.nao_description import robot
from fmus.nao_plant.core import INPUT_NAMES, NaoPlant, PlantConfig
from tests.nao_plant.motions import STAND, vector

LOWER = np.array([robot.JOINT_LIMITS[n.split(".", 1)[1]][0] for n in INPUT_NAMES])
UPPER = np.array([robot.JOINT_LIMITS[n.split(".", 1)[1]][1] for n in INPUT_NAMES])
SPEED = np.array([robot.SPEED_LIMITS[n.split(".", 1)[1]] for n in INPUT_NAMES])


class PositionServoReference:
    """The scene with position servos and the per-physics-step rate limiter in Python."""

    def __init__(self, config: PlantConfig) -> None:
        spec = mujoco.MjSpec.from_file(str(robot.scene_path("ball" if config.ball else "floor")))
        for actuator in spec.actuators:
            joint = actuator.target
            actuator.dyntype = mujoco.mjtDyn.mjDYN_NONE
            actuator.actlimited = mujoco.mjtLimited.mjLIMITED_FALSE
            actuator.actearly = False
            actuator.ctrlrange = robot.JOINT_LIMITS[joint]
        for key in spec.keys:
            key.ctrl, key.act = key.act, []
        self.model = spec.compile()
        self.model.opt.timestep = config.physics_timestep
        self.model.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_AUTORESET)
        self.data = mujoco.MjData(self.model)
        mujoco.mj_resetDataKeyframe(self.model, self.data, self.model.key(config.initial_pose).id)
        self.max_delta = SPEED * config.physics_timestep
        self.physics(self.data.ctrl.copy(), round(config.settle_time / config.physics_timestep))
        self.data.time = 0.0

    def physics(self, q_ref: np.ndarray, ticks: int) -> None:
        ctrl = self.data.ctrl
        for _ in range(ticks):
            error = q_ref - ctrl
            reached = np.abs(error) <= self.max_delta
            ctrl[:] = np.where(reached, q_ref, ctrl + np.copysign(self.max_delta, error))
            mujoco.mj_step(self.model, self.data)


def bang_bang_targets(steps: int, seed: int) -> list[np.ndarray]:
    """Targets that jump across the joint ranges every 150 ms, so the rate limit binds most steps."""
    rng = np.random.default_rng(seed)
    stand, targets = vector(STAND), []
    for k in range(steps):
        if k % 15 == 0:
            target = stand + rng.uniform(-0.3, 0.3, len(stand)) * (UPPER - LOWER) * 0.3
            target = np.clip(target, LOWER, UPPER)
        targets.append(target)
    return targets


@pytest.mark.parametrize("config", [PlantConfig(), PlantConfig(initial_pose="kick-ready", ball=True),
                                    PlantConfig(physics_timestep=0.0005, settle_time=0.5)],
                         ids=["stand", "kick-ready-ball", "0.5ms"])
def test_actuator_dynamics_equal_the_python_rate_limiter_bit_for_bit(config):
    plant = NaoPlant(config)
    reference = PositionServoReference(config)
    np.testing.assert_array_equal(plant.data.qpos, reference.data.qpos)     # after the settling too
    ticks = round(0.01 / config.physics_timestep)
    for q_ref in bang_bang_targets(60, seed=3):
        plant.step_vector(q_ref)
        reference.physics(q_ref, ticks)
        np.testing.assert_array_equal(plant.data.act, reference.data.ctrl)
        np.testing.assert_array_equal(plant.data.qpos, reference.data.qpos)
        np.testing.assert_array_equal(plant.data.qvel, reference.data.qvel)
    assert not np.array_equal(plant.data.act, vector(STAND)), "the targets moved"


def test_a_target_moves_by_the_speed_limit_per_physics_step_and_stops_on_q_ref():
    plant = NaoPlant()
    dt = plant.config.physics_timestep
    start = plant.data.act.copy()
    q_ref = np.clip(start + np.where(np.arange(len(start)) % 2, 1.0, -1.0), LOWER, UPPER)
    for tick in range(1, 400):
        plant.step_vector(q_ref, dt)
        # from the start, tick times the largest move, never past q_ref (rounded as the target sums)
        expected = np.where(np.abs(q_ref - start) <= SPEED * dt * tick, q_ref,
                            start + np.sign(q_ref - start) * SPEED * dt * tick)
        np.testing.assert_allclose(plant.data.act, expected, rtol=0, atol=1e-12)
        # between steps the servo is driven by its target as it is: the model's own clamp and no
        # velocity command, so a forward pass (the outputs) sees the target the step ended on
        assert not plant.data.ctrl.any()
        np.testing.assert_array_equal(plant.model.actuator_actrange, np.column_stack([LOWER, UPPER]))
    np.testing.assert_array_equal(plant.data.act, q_ref)
    force = np.clip(plant.model.actuator_gainprm[:, 0] * (plant.data.act - plant.data.actuator_length),
                    plant.model.actuator_forcerange[:, 0], plant.model.actuator_forcerange[:, 1])
    np.testing.assert_allclose(plant.data.actuator_force, force, rtol=1e-12, atol=1e-12)
