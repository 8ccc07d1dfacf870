"""The nao_plant FMU through FMPy: validation, standing alone, core equality, state, errors, video."""

import math

import numpy as np
import pinocchio as pin
import pytest
from fmpy import simulate_fmu
from fmpy.validation import validate_fmu
from PIL import Image
from scipy.spatial import ConvexHull

from fmus.fmu_runtime.errors import StepError
from fmus.nao_description import aldebaran as A
from fmus.nao_description import robot
from fmus.nao_plant.core import INPUT_NAMES, OUTPUT_NAMES, NaoPlant, PlantConfig
from fmus.nao_plant.fmu import NaoPlantSlave
from fmus.nao_plant.variables import OUTPUTS, PARAMETERS
from tests.fmi_harness import FMI2_ERROR, FMI2_OK, FMI2_WARNING, Instance
from tests.nao_plant.motions import STAND, SingleSupport, stand_vector

pytestmark = pytest.mark.fmu
M_NAO = 5.08


class Plant:
    """An FMU instance with the plant's variables by name, read in one call per type."""

    def __init__(self, fmu, name, logging_on=False, **parameters):
        self.inst = Instance(fmu, name, logging_on=logging_on).initialize(**parameters)
        self.slave = self.inst.slave
        self.time = 0.0
        self.real_outputs = [n for n in OUTPUT_NAMES if n != "fallen"]
        self._out_vr = [fmu.vr[n] for n in self.real_outputs]
        self._in_vr = [fmu.vr[n] for n in INPUT_NAMES]
        self._fallen_vr = [fmu.vr["fallen"]]

    def step(self, q_ref, h=0.01):
        self.slave.setReal(self._in_vr, list(q_ref))
        self.slave.doStep(self.time, h)
        self.time += h

    def values(self):
        return self.slave.getReal(self._out_vr)

    def outputs(self):
        out = dict(zip(self.real_outputs, self.values()))
        out["fallen"] = bool(self.slave.getBoolean(self._fallen_vr)[0])
        return out


def test_validates_with_no_problems(plant_fmu_path):
    assert validate_fmu(str(plant_fmu_path)) == []


def test_model_description_declares_the_contract(plant_fmu):
    variables = {v.name: v for v in plant_fmu.description.modelVariables}
    assert plant_fmu.description.coSimulation.canHandleVariableCommunicationStepSize
    assert plant_fmu.description.coSimulation.canGetAndSetFMUstate
    for name in INPUT_NAMES:
        v = variables[name]
        joint = name.split(".", 1)[1]
        assert (v.causality, v.unit) == ("input", "rad")
        assert float(v.start) == STAND[joint]
        assert (float(v.min), float(v.max)) == robot.JOINT_LIMITS[joint]
    for name in OUTPUT_NAMES:
        assert variables[name].causality == "output" and variables[name].description
    assert variables["fallen"].type == "Boolean"
    units = {v.name: v.unit for v in plant_fmu.description.modelVariables}
    assert units["fsr.L.FL"] == "kg" and units["truth.ankle_moment.y"] == "N.m" and units["acc.z"] == "m/s2"
    assert variables["video.path"].type == "String" and variables["video.path"].start == ""


def test_simulate_fmu_runs_it(plant_fmu_path):
    result = simulate_fmu(str(plant_fmu_path), stop_time=1.0, output_interval=0.01,
                          output=["fsr.L.FL", "fsr.R.RR", "truth.zmp.x", "fallen"])
    assert len(result) == 101 and result["time"][-1] == pytest.approx(1.0)
    assert not result["fallen"].any()
    assert np.all(result["fsr.L.FL"] > 0.2)


def torso_height_from_encoders(pin_model, pin_data, out):
    """Forward kinematics of the encoder angles: torso origin above the left sole (foot flat)."""
    q = pin.neutral(pin_model)
    for joint in robot.JOINT_NAMES:
        q[pin_model.joints[pin_model.getJointId(joint)].idx_q] = out[f"q.{joint}"]
    pin.framesForwardKinematics(pin_model, pin_data, q)
    foot = pin_data.oMf[pin_model.getFrameId("LFoot", pin.FrameType.BODY)]
    right = pin_data.oMf[pin_model.getFrameId("RFoot", pin.FrameType.BODY)]
    torso_in_foot = foot.inverse() * pin_data.oMf[pin_model.getFrameId("Torso", pin.FrameType.BODY)]
    right_in_left = foot.inverse() * right
    return torso_in_foot.translation[2] + A.FOOT_HEIGHT, right_in_left


def test_fmu_alone_stands_for_5_s(plant_fmu):
    plant = Plant(plant_fmu, "stand")
    pin_model = robot.load_pinocchio()
    pin_data = pin_model.createData()
    heights, sums = [], []
    for _ in range(500):
        plant.step(stand_vector())        # the inputs' start values: nothing set, nothing moves
        out = plant.outputs()
        assert not out["fallen"]
        sums.append(sum(out[f"fsr.{s}.{f}"] for s in "LR" for f in A.FSR_ORDER))
        height, right_in_left = torso_height_from_encoders(pin_model, pin_data, out)
        heights.append(height)
        # support polygon: the eight FSR contact points, the right foot's placed by kinematics
        points = [A.FSR_POSITIONS["L"][f] for f in A.FSR_ORDER]
        points += [(right_in_left * np.array([*A.FSR_POSITIONS["R"][f], -A.FOOT_HEIGHT]))[:2] for f in A.FSR_ORDER]
        hull = ConvexHull(np.array(points))
        zmp = np.array([out["truth.zmp.x"], out["truth.zmp.y"]])
        assert np.all(hull.equations[:, :2] @ zmp + hull.equations[:, 2] < -0.01)
    assert np.ptp(heights) < 0.005
    assert np.all(np.abs(np.array(sums) - M_NAO) < 0.01 * M_NAO)


def test_fmu_outputs_equal_the_core(plant_fmu):
    config = dict(seed=9, fsr_gain_error=0.15, fsr_noise=0.01, acc_noise=0.05, gyro_noise=0.01,
                  fsr_dropout_rate=0.5, fsr_dropout_duration=0.05)
    plant = Plant(plant_fmu, "equal", **{f"sensor.{k}": v for k, v in config.items() if k != "seed"},
                  seed=config["seed"])
    core = NaoPlant(PlantConfig(**config))
    motion = SingleSupport()
    for _ in range(250):
        q_ref = motion.q_ref(core.time)
        plant.step(q_ref)
        core.step_vector(q_ref)
        assert plant.outputs() == core.outputs()


def run(plant, steps, motion):
    rows = []
    for _ in range(steps):
        plant.step(motion.q_ref(round(plant.time, 9)))
        rows.append(plant.values())
    return np.array(rows)


def test_state_rollback_is_bit_identical_and_serialisable(plant_fmu):
    motion = SingleSupport()
    plant = Plant(plant_fmu, "rollback", seed=2, **{"sensor.acc_noise": 0.05, "sensor.fsr_noise": 0.01})
    run(plant, 190, motion)                        # at the lift: the right foot leaving the floor
    saved = plant.slave.getFMUstate()
    first = run(plant, 40, motion)
    plant.slave.setFMUstate(saved)
    plant.time = 1.9
    np.testing.assert_array_equal(run(plant, 40, motion), first)
    blob = plant.slave.serializeFMUstate(saved)
    other = Plant(plant_fmu, "restored", seed=2, **{"sensor.acc_noise": 0.05, "sensor.fsr_noise": 0.01})
    other.slave.setFMUstate(other.slave.deSerializeFMUstate(blob))
    other.time = 1.9
    np.testing.assert_array_equal(run(other, 40, motion), first)
    plant.slave.freeFMUstate(saved)


def test_two_instances_are_independent(plant_fmu):
    motion = SingleSupport()
    a = Plant(plant_fmu, "a")
    b = Plant(plant_fmu, "b")
    quiet = b.values()
    moving = run(a, 150, motion)
    assert b.values() == quiet, "stepping a leaves b alone"
    c = Plant(plant_fmu, "c")
    for k in range(150):                           # interleaved with a busy neighbour
        c.step(motion.q_ref(round(c.time, 9)))
        b.step(stand_vector())
        np.testing.assert_array_equal(c.values(), moving[k])


def test_same_seed_twice_gives_identical_results(plant_fmu):
    noise = {"sensor.acc_noise": 0.05, "sensor.gyro_noise": 0.01, "sensor.fsr_gain_error": 0.2,
             "sensor.fsr_dropout_rate": 1.0, "sensor.fsr_dropout_duration": 0.05}
    motion = SingleSupport()
    first = run(Plant(plant_fmu, "s1", seed=5, **noise), 100, motion)
    second = run(Plant(plant_fmu, "s2", seed=5, **noise), 100, motion)
    third = run(Plant(plant_fmu, "s3", seed=6, **noise), 100, motion)
    np.testing.assert_array_equal(first, second)
    assert not np.array_equal(first, third)


def test_nan_input_is_fmi2error_naming_the_variable_and_the_plant_goes_on(plant_fmu):
    plant = Plant(plant_fmu, "nan")
    inst = plant.inst
    assert inst.status_of(lambda: inst.set(**{"q_ref.LKneePitch": math.nan})) == FMI2_ERROR
    assert "input q_ref.LKneePitch = nan is not a finite number" in inst.last().text
    assert inst.status_of(lambda: inst.set(**{"q_ref.HeadPitch": 2.0})) == FMI2_ERROR
    assert "q_ref.HeadPitch = 2.0 is outside" in inst.last().text
    plant.step(stand_vector())
    assert not plant.outputs()["fallen"] and plant.outputs()["fsr.L.FL"] > 0.2


def test_step_sizes_multiples_of_the_physics_step_only(plant_fmu):
    plant = Plant(plant_fmu, "steps")
    core = NaoPlant()
    plant.step(stand_vector(), 0.02)
    core.step_vector(stand_vector(), 0.02)
    assert plant.outputs() == core.outputs()
    assert plant.inst.status_of(lambda: plant.slave.doStep(0.02, 0.0015)) == FMI2_ERROR
    assert ("communication step 0.0015 s at t = 0.02 s is not a whole multiple of the physics timestep 0.001 s"
            in plant.inst.last().text)


def test_a_step_longer_than_mujoco_counts_is_refused_naming_fmi2DoStep(plant_fmu):
    """A step of 1e300 s is a whole multiple of the physics timestep, but more timesteps than
    mj_step takes (a C int): it ended in an internal error with a traceback (property tests)."""
    plant = Plant(plant_fmu, "long")
    assert plant.inst.status_of(lambda: plant.slave.doStep(0.0, 1e300)) == FMI2_ERROR
    assert plant.inst.last().text == ("nao_plant 'long': fmi2DoStep: communication step 1e+300 s at t = 0.0 s is "
                                      "more than 2147483647 physics timesteps of 0.001 s")
    plant.step(stand_vector())
    core = NaoPlant()
    core.step_vector(stand_vector())
    assert plant.outputs() == core.outputs()


@pytest.mark.parametrize("values, message", [
    ({"physics.timestep": 0.003}, "parameter physics.timestep = 0.003 must divide the 0.01 s communication step"),
    ({"sensor.fsr_dropout_rate": 2.0, "sensor.fsr_dropout_duration": 0.0},
     "parameter sensor.fsr_dropout_duration = 0.0 must be > 0 when the dropout rate is > 0"),
    ({"sensor.encoder_resolution": 2.2250738585e-313},
     "parameter sensor.encoder_resolution = 2.2250738585e-313 must be 0 (no quantisation) or at least 1e-15 rad"),
])
def test_bad_parameter_is_fmi2error_naming_it_by_its_fmi_name_with_one_prefix(plant_fmu, values, message):
    inst = Instance(plant_fmu, "badparam")
    assert inst.initialize_status(**values) == FMI2_ERROR
    assert inst.last().text == f"nao_plant 'badparam': {message}"


def test_a_video_path_in_a_missing_folder_is_fmi2error_naming_the_parameter(plant_fmu, tmp_path):
    """It said 'video path', not the parameter video.path (found by the property tests)."""
    path = tmp_path / "missing" / "kick.gif"
    inst = Instance(plant_fmu, "video_path")
    assert inst.initialize_status(**{"video.path": str(path)}) == FMI2_ERROR
    assert inst.last().text == (f"nao_plant 'video_path': parameter video.path = {str(path)!r}: directory "
                                f"{str(path.parent)!r} does not exist")


def test_every_core_parameter_error_can_be_named_by_its_fmi_parameter():
    from dataclasses import fields

    from fmus.nao_plant.fmu import FMI_NAMES

    names = {p.name for p in PARAMETERS}
    for f in fields(PlantConfig):
        assert set(FMI_NAMES[f.name]) <= names, f.name


def test_initial_pose_is_one_of_the_keyframes(plant_fmu):
    inst = Instance(plant_fmu, "badpose")
    assert inst.status_of(lambda: inst.set(initial_pose="sit")) == FMI2_ERROR
    assert "initial_pose = 'sit' is not one of ['stand', 'kick-ready']" in inst.last().text


def test_messages_go_through_the_fmi_logger(plant_fmu):
    plant = Plant(plant_fmu, "loud", logging_on=True)
    assert any(m.status == FMI2_OK and "pose 'stand'" in m.text for m in plant.inst.messages)
    lean = dict(STAND, LAnklePitch=0.5, RAnklePitch=0.5, LHipPitch=-1.2, RHipPitch=-1.2)
    for _ in range(300):
        plant.step([lean[n.split(".", 1)[1]] for n in INPUT_NAMES])
        if plant.outputs()["fallen"]:
            break
    warnings = [m for m in plant.inst.messages if m.status == FMI2_WARNING]
    assert len(warnings) == 1 and "the robot has fallen at t = " in warnings[0].text


def test_video_is_written_at_terminate(plant_fmu, tmp_path):
    path = tmp_path / "run.gif"
    plant = Plant(plant_fmu, "video", logging_on=True, **{"video.path": str(path), "video.fps": 25.0,
                                                         "video.width": 160, "video.height": 120})
    turn = dict(STAND, HeadYaw=1.5, LShoulderPitch=-1.0)   # a changing picture (GIF merges equal frames)
    for _ in range(30):
        plant.step([turn[n.split(".", 1)[1]] for n in INPUT_NAMES])
    assert plant.inst.status_of(plant.slave.terminate) == FMI2_OK
    with Image.open(path) as gif:
        assert gif.size == (160, 120)
        assert gif.n_frames == 8            # t = 0, 0.04, ..., 0.28 s
        durations = []
        for k in range(gif.n_frames):
            gif.seek(k)
            durations.append(gif.info["duration"])
        assert durations == [40] * 8
    assert any("wrote 8 frames" in m.text for m in plant.inst.messages)


def test_a_restored_state_rolls_the_video_back_with_it(plant_fmu, tmp_path):
    path = tmp_path / "rollback.gif"
    plant = Plant(plant_fmu, "video_state", **{"video.path": str(path), "video.fps": 25.0,
                                               "video.width": 80, "video.height": 60})
    turn = [dict(STAND, HeadYaw=0.05 * k)[n.split(".", 1)[1]] for k in range(30) for n in INPUT_NAMES]
    for k in range(10):
        plant.step(turn[23 * k:23 * k + 23])
    saved = plant.slave.getFMUstate()                     # t = 0.1 s: frames at 0, 0.04, 0.08 s
    for k in range(10, 30):
        plant.step(turn[23 * k:23 * k + 23])
    plant.slave.setFMUstate(saved)
    plant.time = 0.1
    for k in range(10, 20):
        plant.step(turn[23 * k:23 * k + 23])
    assert plant.inst.status_of(plant.slave.terminate) == FMI2_OK
    with Image.open(path) as gif:
        assert gif.n_frames == 6                          # and 0.12, 0.16, 0.2 s after the rollback


def test_unstable_physics_becomes_step_error(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)             # MuJoCo's MUJOCO_LOG.TXT
    slave = NaoPlantSlave(instance_name="direct")
    slave.setup_experiment(0.0)
    slave.enter_initialization_mode()
    slave.exit_initialization_mode()
    slave.core.data.qvel[8] = math.nan
    with pytest.raises(StepError, match=r"^nao_plant 'direct': physics unstable at t = 0.001 s"):
        slave.do_step(0.0, 0.01)


def test_a_step_whose_physics_blows_up_is_undone_and_the_next_one_works(tmp_path, monkeypatch):
    """The plant core latches a physics failure; the FMU's transactional step undoes the step
    instead, so the same step with the same inputs then gives what an undisturbed plant gives."""
    monkeypatch.chdir(tmp_path)             # MuJoCo's MUJOCO_LOG.TXT
    plants = [NaoPlantSlave(instance_name=name) for name in ("undisturbed", "blown")]
    for slave in plants:
        slave.setup_experiment(0.0)
        slave.enter_initialization_mode()
        slave.exit_initialization_mode()
        slave.do_step(0.0, 0.01)
    undisturbed, blown = plants
    advance = NaoPlant._advance

    def blowing_up(plant, *args, **kwargs):
        advance(plant, *args, **kwargs)
        plant.data.qvel[8] = math.nan

    monkeypatch.setattr(NaoPlant, "_advance", blowing_up)
    with pytest.raises(StepError, match=r"^nao_plant 'blown': physics unstable at t = 0.020 s"):
        blown.do_step(0.01, 0.01)
    monkeypatch.undo()
    assert blown.core.time == 0.01 and blown.own_time() == 0.01
    for k in range(1, 4):
        for slave in plants:
            slave.do_step(k * 0.01, 0.01)
        assert blown.core.values == undisturbed.core.values


def test_variable_table_matches_the_core():
    # the wrapper's getters index the core's values by the table's order
    assert tuple(o.name for o in OUTPUTS) == OUTPUT_NAMES
    assert {p.key for p in PARAMETERS} >= {f for f in PlantConfig.__dataclass_fields__
                                           if f not in ("acc_offset", "ball_position")}


def test_readme_lists_every_variable():
    from pathlib import Path

    import fmus.nao_plant

    readme = (Path(fmus.nao_plant.__file__).parent / "README.md").read_text()
    for name in [o.name for o in OUTPUTS if not o.name.startswith("q.")] + [p.name for p in PARAMETERS]:
        assert f"`{name}`" in readme, name


@pytest.mark.parametrize("sign", [1.0, -1.0])
def test_the_sensor_parameters_extremes_keep_the_outputs_in_their_declared_ranges(plant_fmu, sign):
    """The widest sensors, offsets and noise the parameters allow: every step is accepted (a step
    whose output left its declared range would be refused), and the readings reach into the ranges."""
    from fmus.nao_description import signal_ranges as ranges
    from fmus.nao_plant.core import PARAMETER_RANGES

    extremes = {"sensor.acc_range": ranges.ACC_RANGE_MAX, "sensor.gyro_range": ranges.GYRO_RANGE_MAX,
                "sensor.fsr_offset": sign * ranges.FSR_OFFSET_LIMIT, "sensor.fsr_noise": ranges.FSR_NOISE_MAX,
                "sensor.acc_noise": PARAMETER_RANGES["acc_noise"][1], "sensor.gyro_noise": PARAMETER_RANGES["gyro_noise"][1],
                **{f"sensor.acc_offset.{a}": sign * PARAMETER_RANGES["acc_offset"][1] for a in "xyz"},
                "sensor.fsr_gain_error": 0.99, "sensor.encoder_resolution": 0.1, "physics.settle_time": 0.5}
    plant = Plant(plant_fmu, "extremes", **extremes)
    low, high = ranges.fsr_range()
    readings = []
    for _ in range(100):
        plant.step(stand_vector())
        out = plant.outputs()
        readings += [out[f"fsr.{s}.{f}"] for s in "LR" for f in A.FSR_ORDER]
    assert low <= min(readings) and max(readings) <= high
    assert (max(readings) if sign > 0 else -min(readings)) > 2.0     # offset plus a few deviations of noise


def test_the_declared_output_ranges(plant_fmu):
    from fmus.nao_description import signal_ranges as ranges

    found = {v.name: (v.min, v.max) for v in plant_fmu.description.modelVariables if v.causality == "output"}
    assert found["q.LKneePitch"] == tuple(str(b) for b in ranges.encoder_range("LKneePitch"))
    assert found["acc.x"] == tuple(str(b) for b in ranges.acc_range())
    assert found["fsr.L.FL"] == tuple(str(b) for b in ranges.fsr_range())
    assert found["truth.zmp.x"] == (None, None)


def test_the_fast_output_check_refuses_what_the_per_value_scan_names(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    slave = NaoPlantSlave(instance_name="scan")
    slave.setup_experiment(0.0)
    slave.enter_initialization_mode()
    slave.exit_initialization_mode()
    slave.do_step(0.0, 0.01)
    out = slave.core.output_vector
    for name, value, why in (("q.HeadYaw", 3.0, "is outside its declared range"), ("gyro.z", math.nan,
                                                                                     "is not a finite number")):
        saved = out.copy()
        out[OUTPUT_NAMES.index(name)] = value
        slave.core.values = out.tolist()
        assert not slave.outputs_in_range()
        assert slave._bad_output()[0] == name and slave._bad_output()[2].startswith(why)
        out[:] = saved
        slave.core.values = out.tolist()
        assert slave.outputs_in_range()
