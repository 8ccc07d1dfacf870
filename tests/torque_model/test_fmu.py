"""The torque_model FMU through FMPy: validation, units, outputs equal to the core's, errors, state."""

import math
import shutil
import zipfile

import numpy as np
import pytest
from fmpy.validation import validate_fmu
from lxml import etree

from fmus.torque_model.core import INPUT_NAMES, OUTPUT_NAMES, TorqueModel
from fmus.torque_model.parameters import TorqueModelParameters, parameter_fields
from tests.fmi_harness import FMI2_ERROR, Instance

from .standing_simulation import simulate

pytestmark = pytest.mark.fmu
DT = 0.01


@pytest.fixture(scope="module")
def samples():
    return simulate(duration=1.5, settle=0.5, amplitude=0.3, frequency=1.0)


def drive(inst, samples, first_step=0):
    """Set each sample's inputs, step from t = k dt (k from first_step: the FMU's time), read the outputs."""
    rows = []
    for k, s in enumerate(samples, start=first_step):
        inst.set(**s.inputs)
        inst.slave.doStep(k * DT, DT)
        rows.append(inst.get(*OUTPUT_NAMES))
    return np.array(rows)


def core_outputs(samples, parameters=None):
    core = TorqueModel(parameters)
    rows = []
    for s in samples:
        core.step(s.inputs)
        rows.append([core.outputs()[n] for n in OUTPUT_NAMES])
    return np.array(rows)


def test_fmu_validates_without_problems(torque_model_fmu_path):
    assert validate_fmu(str(torque_model_fmu_path)) == []


def test_every_variable_has_a_description_and_the_physical_ones_a_unit(torque_model_fmu_path):
    with zipfile.ZipFile(torque_model_fmu_path) as z:
        root = etree.fromstring(z.read("modelDescription.xml"))
    variables = {v.get("name"): v for v in root.iterfind("ModelVariables/ScalarVariable")}
    assert set(INPUT_NAMES) | set(OUTPUT_NAMES) | {f.name for f in parameter_fields()} == set(variables)
    assert all(v.get("description") for v in variables.values())
    units = {n: variables[n].find("Real").get("unit") for n in
             ("q.LKneePitch", "acc.x", "gyro.z", "fsr.R.RR", "M.leg", "zmp.rigid_body_y", "com.z", "cycle",
              "rigid_body_jerk_psd", "cart_table_cutoff")}
    assert units == {"q.LKneePitch": "rad", "acc.x": "m/s2", "gyro.z": "rad/s", "fsr.R.RR": "kg", "M.leg": "N.m",
                     "zmp.rigid_body_y": "m", "com.z": "m", "cycle": "s", "rigid_body_jerk_psd": "rad2/s5",
                     "cart_table_cutoff": "Hz"}
    assert {n: variables[n].get("causality") for n in ("q.HeadYaw", "M.total", "tau_body", "rigid_body_base")} == \
        {"q.HeadYaw": "input", "M.total": "output", "tau_body": "parameter", "rigid_body_base": "parameter"}
    assert float(variables["tau_body"].find("Real").get("start")) == 0.65
    assert float(variables["tau_dalembert"].find("Real").get("start")) == 0.55


def test_outputs_equal_the_cores(torque_model_fmu, samples):
    inst = Instance(torque_model_fmu, "equal").initialize()
    np.testing.assert_array_equal(drive(inst, samples), core_outputs(samples))


def test_parameters_reach_the_core(torque_model_fmu, samples):
    changes = {"tau_body": 0.9, "rigid_body_base": "imu", "rigid_body_clamp": False}
    inst = Instance(torque_model_fmu, "parameters").initialize(**changes)
    expected = core_outputs(samples[:40], TorqueModelParameters(**changes))
    np.testing.assert_array_equal(drive(inst, samples[:40]), expected)


def test_initial_outputs_are_the_cores(torque_model_fmu):
    inst = Instance(torque_model_fmu, "initial").initialize()
    assert inst.get(*OUTPUT_NAMES) == [TorqueModel().outputs()[n] for n in OUTPUT_NAMES]


def test_nan_input_is_fmi2error_naming_it_and_the_instance_lives_on(torque_model_fmu, samples):
    inst = Instance(torque_model_fmu, "nan").initialize()
    assert inst.status_of(lambda: inst.set(**{"acc.x": math.nan})) == FMI2_ERROR
    assert "input acc.x = nan is not a finite number" in inst.last().text
    inst.set(**samples[0].inputs)
    inst.slave.doStep(0.0, DT)
    assert inst.get("com.x") == [pytest.approx(core_outputs(samples[:1])[0][OUTPUT_NAMES.index("com.x")])]


def test_bad_parameter_is_fmi2error_at_initialisation(torque_model_fmu):
    inst = Instance(torque_model_fmu, "badtau")
    assert inst.initialize_status(tau_body=1.0) == FMI2_ERROR
    assert "tau_body" in inst.last().text and "[0, 1)" in inst.last().text


def test_a_step_other_than_the_cycle_is_refused(torque_model_fmu):
    inst = Instance(torque_model_fmu, "dt").initialize()
    assert inst.status_of(lambda: inst.slave.doStep(0.0, 0.02)) == FMI2_ERROR
    assert "takes communication steps of cycle = 0.01 s only" in inst.last().text
    inst = Instance(torque_model_fmu, "cycle").initialize(cycle=0.02)
    inst.slave.doStep(0.0, 0.02)


def test_state_rollback_is_exact(torque_model_fmu, samples):
    inst = Instance(torque_model_fmu, "state").initialize()
    drive(inst, samples[:30])
    saved = inst.slave.getFMUstate()
    after = drive(inst, samples[30:40], first_step=30)
    inst.slave.setFMUstate(saved)
    np.testing.assert_array_equal(drive(inst, samples[30:40], first_step=30), after)
    data = inst.slave.serializeFMUstate(saved)
    assert len(data) < 100_000


def test_two_instances_with_different_parameters_stay_apart(torque_model_fmu, samples):
    first = Instance(torque_model_fmu, "first").initialize()
    second = Instance(torque_model_fmu, "second").initialize(tau_dalembert=0.9, rigid_body_base="kinematic")
    rows_first, rows_second = [], []
    for k, s in enumerate(samples[:40]):
        for inst, rows in ((first, rows_first), (second, rows_second)):
            inst.set(**s.inputs)
            inst.slave.doStep(k * DT, DT)
            rows.append(inst.get(*OUTPUT_NAMES))
    np.testing.assert_array_equal(rows_first, core_outputs(samples[:40]))
    np.testing.assert_array_equal(
        rows_second, core_outputs(samples[:40], TorqueModelParameters(tau_dalembert=0.9, rigid_body_base="kinematic")))


def test_an_instance_runs_after_the_first_instances_folder_is_gone(torque_model_fmu_path, tmp_path, samples):
    """pythonfmu imports the code once, from the first folder; nao.xml must come from each
    instance's own resources (FMPy's simulate_fmu deletes its folder after its run)."""
    from tests.fmi_harness import LoadedFmu

    first = LoadedFmu.load(torque_model_fmu_path, tmp_path / "first")
    Instance(first, "first").initialize()
    shutil.rmtree(tmp_path / "first")
    second = Instance(LoadedFmu.load(torque_model_fmu_path, tmp_path / "second"), "second").initialize()
    np.testing.assert_array_equal(drive(second, samples[:5]), core_outputs(samples[:5]))


def test_a_straight_support_leg_is_estimated(torque_model_fmu):
    """Before: 'Singular matrix' (fmi2Error) at every step with q.LKneePitch = q.LAnklePitch = 0."""
    inst = Instance(torque_model_fmu, "straight").initialize(**{"q.LKneePitch": 0.0, "q.LAnklePitch": 0.0})
    for k in range(5):
        inst.set(**{"acc.x": 0.3 * math.sin(k)})
        inst.slave.doStep(k * DT, DT)
    values = inst.get(*OUTPUT_NAMES)
    assert all(math.isfinite(v) for v in values)
    assert abs(inst.get("zmp.rigid_body")[0]) < 0.2


@pytest.mark.parametrize("name, value, phrase", [
    ("acc.x", 1e300, "input acc.x = 1e+300 is outside [-156.96, 156.96] m/s2"),
    ("gyro.z", -40.0, "input gyro.z = -40.0 is outside [-34.906"),
    ("fsr.L.FL", 7.0, "input fsr.L.FL = 7.0 is outside [-3.5, 6.048"),
    ("q.LKneePitch", 2.7, "input q.LKneePitch = 2.7 is outside [-0.592"),
])
def test_a_value_no_robot_gives_is_refused(torque_model_fmu, samples, name, value, phrase):
    """Before: acc.x = 1e300 was taken, NumPy printed overflow warnings and zmp.model was 1e241 3 s later."""
    inst = Instance(torque_model_fmu, "range").initialize()
    assert inst.status_of(lambda: inst.set(**{name: value})) == FMI2_ERROR
    assert phrase in inst.last().text
    np.testing.assert_array_equal(drive(inst, samples[:3]), core_outputs(samples[:3]))


def test_every_input_declares_the_range_its_source_gives(torque_model_fmu):
    from fmus.nao_description import signal_ranges

    ranges = {v.name: (float(v.min), float(v.max)) for v in torque_model_fmu.description.modelVariables
              if v.causality == "input"}
    assert len(ranges) == 38
    assert ranges["acc.z"] == signal_ranges.acc_range() and ranges["gyro.x"] == signal_ranges.gyro_range()
    assert ranges["fsr.R.RR"] == signal_ranges.fsr_range()
    assert ranges["q.HeadYaw"] == signal_ranges.encoder_range("HeadYaw")


def test_an_estimate_beyond_its_range_refuses_the_step_and_the_next_valid_step_works(torque_model_fmu):
    """Every joint flung between the ends of its range each cycle, the accelerometer at +-16 g:
    each input within its range, but no robot's; the thesis model's ZMP leaves +-10 m at the
    third step. The step is refused naming the output and the time and changes nothing: the
    next step (the joints held) gives what an instance that never saw the refused inputs gives."""
    from fmus.nao_description import robot, signal_ranges

    def flung(k):
        values = {f"q.{j}": signal_ranges.encoder_range(j)[k % 2] for j in robot.JOINT_NAMES}
        values.update({f"acc.{a}": signal_ranges.acc_range()[(k + i) % 2] for i, a in enumerate("xyz")})
        return values

    refused, twin = Instance(torque_model_fmu, "flung").initialize(), Instance(torque_model_fmu, "twin").initialize()
    for k in range(2):
        for inst in (refused, twin):
            inst.set(**flung(k))
            inst.slave.doStep(k * DT, DT)
    before = refused.get(*OUTPUT_NAMES)
    refused.set(**flung(2))
    assert refused.status_of(lambda: refused.slave.doStep(2 * DT, DT)) == FMI2_ERROR
    text = refused.last().text
    assert text.startswith("torque_model 'flung': output zmp.model = ") and "at t = 0.03 s" in text
    assert text.endswith("is outside its declared range [-10.0, 10.0] m; the step was undone")
    assert refused.get(*OUTPUT_NAMES) == before
    for inst in (refused, twin):
        inst.set(**flung(1))
        inst.slave.doStep(2 * DT, DT)
    assert refused.get(*OUTPUT_NAMES) == twin.get(*OUTPUT_NAMES)
    assert all(math.isfinite(v) and abs(v) < 1e3 for v in refused.get(*OUTPUT_NAMES))
