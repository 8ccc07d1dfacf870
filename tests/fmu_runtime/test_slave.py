"""ContractSlave behind the status shim, driven by FMPy: errors, checks, state, logging."""

import math

import pytest

from tests.fmi_harness import FMI2_ERROR, FMI2_FATAL, FMI2_OK, Instance, LoadedFmu


@pytest.fixture(scope="module")
def echo(echo_fmu):
    return LoadedFmu.load(echo_fmu)


def step(inst, t=0.0):
    inst.slave.doStep(t, 0.01)


def test_nan_input_is_fmi2error_naming_the_variable_and_the_instance_lives_on(echo):
    inst = Instance(echo, "nan").initialize()
    assert inst.status_of(lambda: inst.set(u=math.nan)) == FMI2_ERROR
    assert inst.last().status == FMI2_ERROR
    assert "input u = nan is not a finite number" in inst.last().text
    inst.set(u=1.5)
    step(inst)
    assert inst.get("y") == [3.0]


def test_out_of_range_input_is_refused_and_nothing_of_the_call_applied(echo):
    inst = Instance(echo, "range").initialize()
    vr = [echo.vr["u"]]
    inst.slave.setReal(vr, [4.0])
    assert inst.status_of(lambda: inst.slave.setReal(vr + vr, [1.0, 11.0])) == FMI2_ERROR
    assert "u = 11.0 is outside [-10.0, 10.0] m" in inst.last().text
    step(inst)
    assert inst.get("y") == [8.0], "the refused call must not have set u = 1.0"


def test_refused_parameter_at_initialisation_names_it(echo):
    inst = Instance(echo, "badgain")
    assert inst.initialize_status(gain=-1.0) == FMI2_ERROR
    assert "parameter gain = -1.0 must be >= 0" in inst.last().text


def test_fixed_parameter_cannot_change_after_initialisation(echo):
    inst = Instance(echo, "fixed").initialize(gain=3.0)
    assert inst.status_of(lambda: inst.set(gain=1.0)) == FMI2_ERROR
    assert "gain is fixed after initialisation" in inst.last().text


def test_wrong_communication_step_is_fmi2error(echo):
    inst = Instance(echo, "dt").initialize()
    assert inst.status_of(lambda: inst.slave.doStep(0.0, 0.02)) == FMI2_ERROR
    assert "takes communication steps of 0.01 s only, got 0.02 s" in inst.last().text


def test_a_python_bug_is_fmi2error_with_traceback_not_a_crash(echo):
    inst = Instance(echo, "bug").initialize(u=7.0)
    assert inst.status_of(lambda: inst.slave.doStep(0.0, 0.01)) == FMI2_ERROR
    assert "internal error in fmi2DoStep: ZeroDivisionError: a bug in the step" in inst.last().text
    assert "Traceback" in inst.last().text
    inst.set(u=1.0)
    step(inst)
    assert inst.get("y") == [2.0]
    inst.slave.terminate()
    inst.slave.freeInstance()


def test_state_rollback_is_exact_and_serialisable(echo):
    inst = Instance(echo, "state").initialize(u=1.0)
    step(inst)
    saved = inst.slave.getFMUstate()
    inst.set(u=2.0)
    step(inst, 0.01)
    after = inst.get("y", "steps")
    inst.slave.setFMUstate(saved)
    assert inst.get("steps", "u") == [1, 1.0], "the input is part of the state"
    inst.set(u=2.0)
    step(inst, 0.01)
    assert inst.get("y", "steps") == after
    data = inst.slave.serializeFMUstate(saved)
    inst.slave.setFMUstate(inst.slave.deSerializeFMUstate(data))
    assert inst.get("steps") == [1]
    inst.slave.freeFMUstate(saved)


def test_instances_are_independent(echo):
    a = Instance(echo, "a").initialize(gain=2.0, u=1.0)
    b = Instance(echo, "b").initialize(gain=5.0, u=1.0)
    step(a)
    assert a.get("y", "steps") == [2.0, 1] and b.get("steps") == [0]
    step(b)
    assert b.get("y") == [5.0]


def test_debug_messages_follow_logging_on_errors_always_shown(echo):
    quiet = Instance(echo, "quiet", logging_on=False).initialize()
    assert not [m for m in quiet.messages if m.status == FMI2_OK]
    loud = Instance(echo, "loud", logging_on=True).initialize()
    # '%' survives a host logger that treats the message as a printf format
    assert any(m.status == FMI2_OK and "configured, 100%% ready" in m.text for m in loud.messages)
    assert quiet.status_of(lambda: quiet.set(u=math.inf)) == FMI2_ERROR
    assert quiet.last().status == FMI2_ERROR


def test_many_instances_in_one_process(echo):
    instances = [Instance(echo, f"i{k}").initialize(u=float(k % 7)) for k in range(25)]
    for inst in instances:
        step(inst)
    assert [inst.get("y")[0] for inst in instances] == [2.0 * (k % 7) for k in range(25)]
    assert all(inst.status_of(inst.slave.terminate) != FMI2_FATAL for inst in instances)


def test_bundled_package_dir_points_into_the_instance_resources(tmp_path):
    from fmus.fmu_runtime.slave import ContractSlave

    class Probe(ContractSlave):
        model_identifier = "probe"

    package = Probe.__module__.split(".")[0]            # this test module's top package
    (tmp_path / package / "nao_description").mkdir(parents=True)
    inside = Probe(instance_name="p", resources=str(tmp_path))
    assert inside.bundled_package_dir("nao_description") == tmp_path / package / "nao_description"
    assert inside.bundled_package_dir("no_such_package") is None
    assert Probe(instance_name="q").bundled_package_dir("nao_description") is None


def test_add_parameters_declares_one_parameter_per_dataclass_field():
    import dataclasses

    from pythonfmu import Boolean, Integer, Real, String

    from fmus.fmu_runtime.errors import InputError
    from fmus.fmu_runtime.slave import ContractSlave

    @dataclasses.dataclass
    class Settings:
        mode: str = dataclasses.field(default="a", metadata={"description": "Mode", "choices": ("a", "b")})
        clamp: bool = dataclasses.field(default=True, metadata={"description": "Clamp"})
        count: int = dataclasses.field(default=3, metadata={"description": "Count", "min": 1, "max": 9})
        gain: float = dataclasses.field(default=0.5, metadata={"description": "Gain", "unit": "m", "min": 0.0})

    class Probe(ContractSlave):
        model_identifier = "probe"

        def __init__(self, **kwargs):
            super().__init__(**kwargs)
            self.settings = dataclasses.asdict(Settings())
            self.add_parameters(dataclasses.fields(Settings), "settings")

    probe = Probe(instance_name="p")
    by_name = {v.name: v for v in probe.vars.values()}
    assert [type(by_name[n]) for n in ("mode", "clamp", "count", "gain")] == [String, Boolean, Integer, Real]
    gain = by_name["gain"].value_reference
    assert (probe.info[gain].unit, probe.info[gain].min, probe.info[gain].start) == ("m", 0.0, 0.5)
    probe.set_real([gain], [2.0])
    probe.set_integer([by_name["count"].value_reference], [7])
    probe.setup_experiment(0.0)
    probe.enter_initialization_mode()          # values are read from initialisation mode on
    assert probe.settings["gain"] == 2.0 and probe.settings["count"] == 7
    probe.settings = {**probe.settings, "gain": 4.0}          # getters read through the attribute
    assert probe.get_real([gain]) == [4.0]
    with pytest.raises(InputError, match="mode = 'c' is not one of"):
        probe.set_string([by_name["mode"].value_reference], ["c"])
    with pytest.raises(InputError, match=r"count = 10 is outside \[1, 9\]"):
        probe.set_integer([by_name["count"].value_reference], [10])


def test_initial_outputs_are_checked_when_the_core_is_built():
    """No output is read as non-finite even before the first step: building a core whose outputs are
    not finite is refused (and leaves the core unbuilt), naming the output."""
    from fmus.fmu_runtime.errors import StepError
    from fmus.fmu_runtime.slave import ContractSlave

    class Probe(ContractSlave):
        model_identifier = "probe"

        def __init__(self, **kwargs):
            super().__init__(**kwargs)
            self.offset = 0.0
            self.add_real("offset", "parameter", "y at t = 0", start=0.0, min=-1e308, max=1e308,
                          getter=lambda: self.offset, setter=lambda v: setattr(self, "offset", v))
            self.add_real("y", "output", "offset * 10", getter=lambda: self.core)

        def configure(self):
            self.core = self.offset * 10.0

    probe = Probe(instance_name="p")
    probe.set_real([0], [1e308])
    probe.setup_experiment(0.5)
    probe.enter_initialization_mode()
    with pytest.raises(StepError, match=r"^probe 'p': output y = inf at t = 0.5 s is not a finite number \(the core"):
        probe.get_real([1])
    assert not probe._configured
    probe.set_real([0], [2.0])
    assert probe.get_real([1]) == [20.0]
