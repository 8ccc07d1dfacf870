"""A step's first physics step reuses the sample's mj_forward (core._forward, mj_step2): the same
physics to the bit as ten full mj_step, and never a stale forward after someone changed the state."""

import mujoco
import numpy as np

from fmus.nao_plant.core import NaoPlant, PlantConfig
from tests.nao_plant.motions import SingleSupport, stand_vector


class FullSteps(NaoPlant):
    """The plant with every physics step a full mj_step (the forward's state never counts as seen)."""

    def _forward(self) -> None:
        super()._forward()
        self._forwarded_state = None


def test_reusing_the_samples_forward_gives_the_physics_of_full_steps_bit_for_bit():
    motion = SingleSupport()
    config = PlantConfig(initial_pose="kick-ready", ball=True, acc_noise=0.05, fsr_noise=0.01)
    reused, full = NaoPlant(config), FullSteps(config)
    step2 = []
    counted = mujoco.mj_step2
    try:
        mujoco.mj_step2 = lambda m, d: (step2.append(d is reused.data), counted(m, d))
        for k in range(200):
            push = (12.0, -5.0) if 60 <= k < 70 else (0.0, 0.0)       # the push changes the state twice
            for plant in (reused, full):
                plant.step_vector(motion.q_ref(k * 0.01), push=push)
            assert reused.values == full.values, f"step {k}"
    finally:
        mujoco.mj_step2 = counted
    assert step2 == [True] * 198            # all but the two steps whose push changed
    assert np.array_equal(reused.get_state()["physics"], full.get_state()["physics"])


def test_a_state_changed_between_steps_takes_a_full_first_physics_step():
    plants = NaoPlant(), FullSteps()
    for plant in plants:
        plant.step_vector(stand_vector())
        plant.data.qpos[2] += 0.01                      # lifted 1 cm: the forward's contacts are stale
        plant.step_vector(stand_vector())
    reused, full = plants
    assert reused.values == full.values

    # what a stale forward would have given: another step, which the test above would see
    stale = NaoPlant()
    stale.step_vector(stand_vector())
    stale.data.qpos[2] += 0.01
    stale._advance(stand_vector(), 10, forwarded=True)
    mujoco.mj_forward(stale.model, stale.data)
    assert not np.array_equal(stale.data.qpos, full.data.qpos)


def test_a_restored_state_is_forwarded_again():
    motion = SingleSupport()
    plant, reference = NaoPlant(), FullSteps()
    for k in range(30):
        for p in (plant, reference):
            p.step_vector(motion.q_ref(k * 0.01))
    saved = plant.get_state()
    for k in range(30, 40):
        plant.step_vector(motion.q_ref(k * 0.01))
    plant.set_state(saved)
    for k in range(30, 60):
        for p in (plant, reference):
            p.step_vector(motion.q_ref(k * 0.01))
        assert plant.values == reference.values
