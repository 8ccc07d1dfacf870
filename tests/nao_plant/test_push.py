"""The plant's push inputs: a force at the torso's CoM, world frame; 0 N changes nothing, bit for bit."""

import mujoco
import numpy as np
import pytest

from fmus.nao_plant.core import INPUT_NAMES, PUSH_FORCE_LIMIT, PUSH_NAMES, NaoPlant, PlantConfig
from fmus.nao_plant.variables import PUSH_INPUTS
from tests.fmi_harness import FMI2_ERROR, Instance
from tests.nao_plant.motions import SingleSupport, stand_vector

TIMESTEP = 0.001


def test_a_zero_push_computes_bit_identically_to_no_push():
    motion = SingleSupport()
    plain, pushed = NaoPlant(), NaoPlant()
    for k in range(150):
        q_ref = motion.q_ref(k * 0.01)
        plain.step(dict(zip(INPUT_NAMES, q_ref)))
        pushed.step({**dict(zip(INPUT_NAMES, q_ref)), "push.force.x": 0.0, "push.force.y": 0.0})
        assert pushed.values == plain.values
    assert np.array_equal(pushed.get_state()["physics"], plain.get_state()["physics"])


def test_the_push_is_the_world_force_at_the_torsos_centre_of_mass():
    """One physics step with the push equals one with MuJoCo's mj_applyFT of the same force at the
    torso's CoM (xipos) into the generalised forces: another path through MuJoCo to the same physics."""
    force = np.array([23.0, -17.0, 0.0])
    plant, reference = NaoPlant(), NaoPlant()
    q_ref = stand_vector()
    plant.step_vector(q_ref, TIMESTEP, push=force[:2])

    m, d = reference.model, reference.data
    torso = m.body("Torso").id
    mujoco.mj_forward(m, d)
    d.qfrc_applied[:] = 0.0
    mujoco.mj_applyFT(m, d, force, np.zeros(3), d.xipos[torso].copy(), torso, d.qfrc_applied)
    reference.step_vector(q_ref, TIMESTEP)
    np.testing.assert_allclose(plant.data.qvel, reference.data.qvel, rtol=0, atol=1e-9)
    np.testing.assert_allclose(plant.data.qpos, reference.data.qpos, rtol=0, atol=1e-12)
    assert np.abs(plant.data.qvel[:3]).max() > 1e-4, "the push must move the robot for this test to mean anything"


@pytest.mark.parametrize("direction", [(1.0, 0.0), (-1.0, 0.0), (0.0, 1.0), (0.0, -1.0)])
def test_a_strong_push_throws_the_robot_the_way_it_pushes(direction):
    plant = NaoPlant()
    start = plant.data.subtree_com[plant.model.body("Torso").id].copy()
    for k in range(120):
        push = (60.0 * direction[0], 60.0 * direction[1]) if k < 10 else (0.0, 0.0)   # 6 N.s
        plant.step_vector(stand_vector(), push=push)
    moved = plant.data.subtree_com[plant.model.body("Torso").id][:2] - start[:2]
    assert plant.fallen
    assert moved @ np.array(direction) > 0.05 and abs(moved @ np.array(direction[::-1])) < 0.05


@pytest.mark.parametrize("value", [PUSH_FORCE_LIMIT * 1.01, -PUSH_FORCE_LIMIT - 1.0, float("nan"), float("inf")])
def test_a_push_outside_its_range_is_refused_naming_it(value):
    plant = NaoPlant()
    before = plant.get_state()["physics"]
    with pytest.raises(ValueError, match=r"input push\.force\.y = .* is not a force within \[-200\.0, 200\.0\] N"):
        plant.step({**dict(zip(INPUT_NAMES, stand_vector())), "push.force.y": value})
    assert np.array_equal(plant.get_state()["physics"], before)


def test_the_fmu_declares_the_push_inputs_and_applies_them(plant_fmu):
    variables = {v.name: v for v in plant_fmu.description.modelVariables}
    assert [name for name, _ in PUSH_INPUTS] == list(PUSH_NAMES)
    for name in PUSH_NAMES:
        v = variables[name]
        assert (v.causality, v.unit, float(v.start)) == ("input", "N", 0.0)
        assert (float(v.min), float(v.max)) == (-PUSH_FORCE_LIMIT, PUSH_FORCE_LIMIT)

    core = NaoPlant(PlantConfig())
    inst = Instance(plant_fmu, "pushed").initialize()
    out_vr = [plant_fmu.vr[n] for n in ("truth.com.x", "truth.com.y", "truth.zmp.x", "acc.x")]
    for k in range(20):
        push = (15.0, 5.0) if 3 <= k < 13 else (0.0, 0.0)
        inst.set(**dict(zip(PUSH_NAMES, push)))
        inst.slave.doStep(k * 0.01, 0.01)
        core.step_vector(stand_vector(), push=push)
        assert inst.slave.getReal(out_vr) == [core.outputs()[n] for n in
                                              ("truth.com.x", "truth.com.y", "truth.zmp.x", "acc.x")]
    # the pushes' inputs are in the FMU state: restored, the next step is the same
    inst.set(**{"push.force.x": -30.0})
    saved = inst.slave.getFMUstate()
    inst.slave.doStep(0.2, 0.01)
    after = inst.slave.getReal(out_vr)
    inst.set(**{"push.force.x": 0.0})
    inst.slave.setFMUstate(saved)
    assert inst.get("push.force.x") == [-30.0]
    inst.slave.doStep(0.2, 0.01)
    assert inst.slave.getReal(out_vr) == after
    assert inst.status_of(lambda: inst.set(**{"push.force.x": 500.0})) == FMI2_ERROR
    inst.slave.freeFMUstate(saved)
    inst.slave.terminate()
    inst.slave.freeInstance()
