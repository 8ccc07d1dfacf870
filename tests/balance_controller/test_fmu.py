"""The balance controller FMU through FMPy: validation, its connectors, outputs equal to the core's."""

import pytest
from fmpy.validation import validate_fmu

from fmus.balance_controller.core import CONTROLLED, INPUTS, OUTPUTS, BalanceController
from fmus.balance_controller.parameters import PARAMETER_SETS
from tests.balance_controller.test_core import inputs
from tests.fmi_harness import FMI2_ERROR, Instance, LoadedFmu

pytestmark = pytest.mark.fmu


@pytest.fixture(scope="module")
def fmu(project_fmu):
    return LoadedFmu.load(project_fmu("balance_controller"))


def test_validates_without_problems(fmu):
    assert validate_fmu(str(fmu.path)) == []


def test_its_gains_are_parameters_and_the_design_is_not_in_it(fmu):
    import zipfile

    variables = {v.name: v for v in fmu.description.modelVariables}
    p = PARAMETER_SETS["simulation"]
    for name, unit in (("omega", "1/s"), ("kalman_gain_position", "1"), ("kalman_gain_velocity", "1/s"),
                       ("lqr_gain_capture", "rad/(m.s)"), ("lqr_gain_offset", "1/s")):
        assert variables[name].causality == "parameter" and float(variables[name].start) == getattr(p, name)
        assert variables[name].unit == unit
    with zipfile.ZipFile(fmu.path) as z:
        names = z.namelist()
    assert any(n.endswith("/balance_controller/core.py") for n in names)
    assert not any(n.endswith("/balance_controller/design.py") for n in names)


def test_declares_the_cores_inputs_and_outputs(fmu):
    variables = {v.name: v for v in fmu.description.modelVariables}
    assert {n for n, v in variables.items() if v.causality == "input"} == set(INPUTS)
    assert {n for n, v in variables.items() if v.causality == "output"} == set(OUTPUTS)
    assert all(variables[f"q_ff.{j}"].unit == "rad" for j in CONTROLLED) and variables["phase"].type == "Integer"


def test_outputs_equal_the_cores(fmu):
    inst = Instance(fmu, "balance").initialize()
    core = BalanceController(PARAMETER_SETS["simulation"], inputs())
    names = [n for n in OUTPUTS if n != "single_support"]
    for k in range(12):
        values = inputs(fsr_left=(2.0 - 0.1 * k, 2.0, 0.1 * k, 0.5), com_x=0.004 * k)
        inst.set(**values)
        inst.slave.doStep(k * 0.01, 0.01)
        core.step(values)
        assert inst.get(*names) == [core.outputs()[n] for n in names]
    assert inst.status_of(lambda: inst.set(**{"q_ff.LAnklePitch": 3.0})) == FMI2_ERROR
