"""The kick-generator FMU through FMPy: validation, parameters, outputs equal to the core's, errors, state."""

import shutil
import zipfile

import pytest
from fmpy.validation import validate_fmu
from lxml import etree

from fmus.fmu_build import builder
from fmus.kick_generator.core import OUTPUT_NAMES, KickGenerator
from fmus.kick_generator.parameters import CYCLE, PARAMETER_SETS, parameter_fields
from tests.fmi_harness import FMI2_ERROR, Instance, LoadedFmu

pytestmark = pytest.mark.fmu


def parameter_values(set_name: str) -> dict:
    p = PARAMETER_SETS[set_name]
    return {f.name: getattr(p, f.name) for f in parameter_fields()}


def test_naokick_build_knows_the_kick_generator():
    assert "kick_generator" in builder.components()


def test_fmu_validates_without_problems(kick_fmu_path):
    assert validate_fmu(str(kick_fmu_path)) == []


def test_variables_units_and_reality_start_values(kick_fmu_path):
    with zipfile.ZipFile(kick_fmu_path) as z:
        root = etree.fromstring(z.read("modelDescription.xml"))
    variables = {v.get("name"): v for v in root.iterfind("ModelVariables/ScalarVariable")}
    for f in parameter_fields():
        v = variables[f.name]
        assert v.get("causality") == "parameter" and v.get("description")
        typed = v[0]
        start = getattr(PARAMETER_SETS["reality"], f.name)
        if typed.tag == "Real":
            assert float(typed.get("start")) == start and typed.get("unit") == f.metadata["unit"]
        elif typed.tag == "Integer":
            assert int(typed.get("start")) == start
        else:
            assert typed.tag == "String" and typed.get("start") == start
    outputs = {n for n, v in variables.items() if v.get("causality") == "output"}
    assert outputs == set(OUTPUT_NAMES)
    assert variables["phase"][0].tag == "Integer" and variables["control_enable"][0].tag == "Boolean"
    assert variables["t_lift"][0].get("unit") == "s" and variables["arm_ff"][0].get("unit") == "rad"
    assert all(variables[f"q_ref.{j}"][0].get("unit") == "rad" for j in ("LHipYawPitch", "RAnkleRoll"))


@pytest.mark.parametrize("set_name", list(PARAMETER_SETS))
def test_outputs_equal_the_cores_over_the_whole_kick(kick_fmu, set_name):
    values = parameter_values(set_name)
    inst = Instance(kick_fmu, f"equal_{set_name}").initialize(**values)
    core = KickGenerator(PARAMETER_SETS[set_name])
    for k in range(round(core.duration / CYCLE) + 10):
        assert dict(zip(OUTPUT_NAMES, inst.get(*OUTPUT_NAMES))) == core.outputs(), f"t = {k * CYCLE:.2f} s"
        inst.slave.doStep(k * CYCLE, CYCLE)
        core.step({})
    assert inst.get("phase") == [5]


def test_bad_parameter_is_fmi2error_naming_it_and_the_value(kick_fmu):
    inst = Instance(kick_fmu, "bad_duration")
    assert inst.initialize_status(kick_duration=0.025) == FMI2_ERROR
    assert "kick_duration = 0.025 s is not a whole number of 10 ms cycles" in inst.last().text


def test_unsupported_support_side_is_refused(kick_fmu):
    inst = Instance(kick_fmu, "bad_side")
    assert inst.initialize_status(support_side="right") == FMI2_ERROR
    assert "support_side = 'right' is not one of ['left']" in inst.last().text


def test_unreachable_kick_is_fmi2error_naming_the_target(kick_fmu):
    inst = Instance(kick_fmu, "too_high")
    assert inst.initialize_status(lift_height=0.08) == FMI2_ERROR
    assert "segment 'lift' (set by lift_height)" in inst.last().text and "right ankle at" in inst.last().text


def test_state_rollback_and_two_instances(kick_fmu):
    a = Instance(kick_fmu, "a").initialize(**parameter_values("simulation"))
    b = Instance(kick_fmu, "b").initialize()
    kick = KickGenerator(PARAMETER_SETS["simulation"]).plan.kick_tick
    for k in range(kick):
        a.slave.doStep(k * CYCLE, CYCLE)
    saved = a.slave.getFMUstate()
    later = []
    for k in range(kick, kick + 5):
        a.slave.doStep(k * CYCLE, CYCLE)
        later.append(a.get(*OUTPUT_NAMES))
    a.slave.setFMUstate(saved)
    assert a.get("phase") == [3]
    for k, expected in zip(range(kick, kick + 5), later):
        a.slave.doStep(k * CYCLE, CYCLE)
        assert a.get(*OUTPUT_NAMES) == expected
    a.slave.freeFMUstate(saved)
    assert b.get("phase", "t_lift") == [0, -1.0]


def test_wrong_step_size_is_refused(kick_fmu):
    inst = Instance(kick_fmu, "dt").initialize()
    assert inst.status_of(lambda: inst.slave.doStep(0.0, 0.02)) == FMI2_ERROR
    assert "takes communication steps of 0.01 s only" in inst.last().text


def test_an_instance_runs_after_the_first_instances_folder_is_gone(kick_fmu_path, tmp_path):
    """pythonfmu imports the code once, from the first folder; the model file must come from each
    instance's own resources (FMPy's simulate_fmu deletes its folder after its run)."""
    first = LoadedFmu.load(kick_fmu_path, tmp_path / "first")
    Instance(first, "first").initialize()
    shutil.rmtree(tmp_path / "first")
    second = Instance(LoadedFmu.load(kick_fmu_path, tmp_path / "second"), "second").initialize()
    second.slave.doStep(0.0, CYCLE)
    assert second.get("phase", "t_lift") == [0, -1.0]


def test_the_output_check_looks_at_every_planned_row_once():
    """outputs_in_range checks all targets of the core once; a target outside its joint range in
    any row (here a later one) is found, and the per-value scan names it when that row is out."""
    import numpy as np

    from fmus.fmu_runtime.errors import StepError
    from fmus.kick_generator.fmu import KickGeneratorSlave

    slave = KickGeneratorSlave(instance_name="rows")
    slave.setup_experiment(0.0)
    slave.enter_initialization_mode()
    slave.exit_initialization_mode()
    assert slave.outputs_in_range()
    core = slave.core
    core.targets = core.targets.copy()
    core.targets[5, 0] = np.nan                     # a later row: the new core is checked anew
    slave.core = copy_of = type(core).__new__(type(core))
    copy_of.__dict__.update(core.__dict__)
    assert not slave.outputs_in_range()
    for k in range(4):                              # rows 1..4 are fine: the per-value scan lets them pass
        slave.do_step(k * 0.01, 0.01)
    assert slave._bad_output() is None
    with pytest.raises(StepError, match=r"output q_ref.HeadYaw = nan at t = 0.05 s is not a finite number; the step"):
        slave.do_step(0.04, 0.01)
    assert slave.core.tick == 4
