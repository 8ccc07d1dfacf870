"""The push source FMU through FMPy: validation, its variables, outputs equal to the core's, refusals."""

import pytest
from fmpy import simulate_fmu
from fmpy.validation import validate_fmu

from fmus.push_source.core import PushParameters, PushSource
from tests.fmi_harness import FMI2_ERROR, Instance, LoadedFmu

pytestmark = pytest.mark.fmu


@pytest.fixture(scope="module")
def fmu_path(project_fmu):
    return project_fmu("push_source")


def test_validates_without_problems(fmu_path):
    assert validate_fmu(str(fmu_path)) == []


def test_declares_the_pulse_and_the_plants_push_connectors(fmu_path):
    variables = {v.name: v for v in LoadedFmu.load(fmu_path).description.modelVariables}
    assert {n: (v.causality, v.unit) for n, v in variables.items()} == {
        "start_time": ("parameter", "s"), "duration": ("parameter", "s"), "force_x": ("parameter", "N"),
        "force_y": ("parameter", "N"), "push.force.x": ("output", "N"), "push.force.y": ("output", "N")}
    assert (float(variables["push.force.x"].min), float(variables["push.force.x"].max)) == (-200.0, 200.0)


def test_outputs_equal_the_cores(fmu_path):
    pulse = dict(start_time=0.1, duration=0.035, force_x=-20.0, force_y=8.0)
    result = simulate_fmu(str(fmu_path), stop_time=0.3, output_interval=0.01, start_values=pulse)
    core = PushSource(PushParameters(**pulse))
    for row in result:
        assert (row["push.force.x"], row["push.force.y"]) == tuple(core.outputs().values())
        core.step({})
    assert sum(result["push.force.x"]) * 0.01 == pytest.approx(-20.0 * 0.035)


def test_a_force_beyond_the_plants_range_is_fmi2error(fmu_path):
    inst = Instance(LoadedFmu.load(fmu_path), "strong")
    inst.slave.setupExperiment(startTime=0.0)
    inst.slave.enterInitializationMode()
    assert inst.status_of(lambda: inst.set(force_x=201.0)) == FMI2_ERROR
    assert "force_x = 201.0 is outside [-200.0, 200.0] N" in inst.last().text
