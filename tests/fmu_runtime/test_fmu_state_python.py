"""The Python side of the FMU state on its own (no status shim: pythonfmu's Windows export, or a
wrapper called directly): it refuses by itself, and its decoder never raises (an exception there
is fmi2Fatal in pythonfmu)."""

from __future__ import annotations

import copy
import os
import pickle

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from fmus.arm_passthrough.fmu import ArmPassThroughSlave
from fmus.fmu_runtime.errors import InputError
from fmus.fmu_runtime.fmu_state import REJECTED_MAGIC, FmuState, RejectedState
from fmus.kick_generator.fmu import KickGeneratorSlave
from fmus.pid_antiwindup.fmu import PidAntiwindupSlave
from fmus.torque_model.core import start_inputs
from fmus.torque_model.fmu import TorqueModelSlave


def stepped(cls, steps=4, **attributes):
    slave = cls(instance_name="direct", resources=None)
    for name, value in attributes.items():
        setattr(slave, name, value)
    slave.setup_experiment(0.0)
    slave.enter_initialization_mode()
    slave.exit_initialization_mode()
    for k in range(steps):
        slave.do_step(0.01 * k, 0.01)
    return slave


def outputs(slave):
    return [slave.vars[vr].getter() for vr in sorted(slave.vars) if slave._causality[vr] == "output"]


def then_steps_like(slave, twin, k=4):
    assert outputs(slave) == outputs(twin)
    slave.do_step(0.01 * k, 0.01)
    twin.do_step(0.01 * k, 0.01)
    assert outputs(slave) == outputs(twin)


class RunsACommand:
    def __init__(self, marker):
        self.marker = marker

    def __reduce__(self):
        return os.system, (f"touch {self.marker}",)


def test_a_state_of_another_fmu_is_refused_by_name():
    pid, twin = stepped(PidAntiwindupSlave, zmp=0.08, enable=True), stepped(PidAntiwindupSlave, zmp=0.08, enable=True)
    arm = stepped(ArmPassThroughSlave)
    with pytest.raises(InputError, match=r"^pid_antiwindup 'direct': fmi2SetFMUstate refused, the instance is "
                                         r"unchanged: state of arm_passthrough \(guid -\) given to pid_antiwindup$"):
        pid.restore(arm.snapshot())
    with pytest.raises(InputError, match=r"a object is not an FMU state of pid_antiwindup"):
        pid.restore(object())
    then_steps_like(pid, twin)


def test_the_decoder_never_raises_and_never_unpickles(tmp_path):
    marker = tmp_path / "ran"
    pid = stepped(PidAntiwindupSlave)
    for data in (pickle.dumps(RunsACommand(marker)), b"", b"\0" * 500, "text", None):
        rejected = PidAntiwindupSlave._fmu_state_from_bytes(data)
        assert isinstance(rejected, RejectedState)
        assert PidAntiwindupSlave._fmu_state_to_bytes(rejected).startswith(REJECTED_MAGIC)
        with pytest.raises(InputError, match="not a serialised state of pid_antiwindup"):
            pid.restore(rejected)
    assert not marker.exists()
    arm_bytes = ArmPassThroughSlave._fmu_state_to_bytes(stepped(ArmPassThroughSlave).snapshot())
    refused = PidAntiwindupSlave._fmu_state_from_bytes(arm_bytes)
    assert refused.rejected_reason == "state of arm_passthrough (guid ) given to pid_antiwindup"
    good = PidAntiwindupSlave._fmu_state_from_bytes(PidAntiwindupSlave._fmu_state_to_bytes(pid.snapshot()))
    assert isinstance(good, FmuState)
    pid.restore(good)


@settings(max_examples=100, deadline=None, derandomize=True)
@given(st.binary(max_size=300))
def test_any_bytes_give_a_state_or_a_rejection(data):
    assert isinstance(ArmPassThroughSlave._fmu_state_from_bytes(data), (FmuState, RejectedState))


def test_a_state_that_cannot_be_serialised_gives_its_reason_not_an_exception():
    state = stepped(ArmPassThroughSlave).snapshot()
    state.state_data["core"]["ticks"] = object()
    assert ArmPassThroughSlave._fmu_state_to_bytes(state).startswith(
        REJECTED_MAGIC + b"arm_passthrough: this FMU state cannot be serialised: state field state.core.ticks")


@pytest.mark.parametrize("cls, break_core", [
    (TorqueModelSlave, lambda core: core["rigid_body"].update(unclamped=[0.0, 0.0])),
    (KickGeneratorSlave, lambda core: core.update(tick=-1)),
])
def test_a_refused_state_keeps_the_core_object_itself(cls, break_core):
    """torque_model and kick_generator used to replace their core before refusing."""
    slave, twin = stepped(cls), stepped(cls)
    core = slave.core
    state = slave.snapshot()
    slave.do_step(0.04, 0.01)
    twin.do_step(0.04, 0.01)
    broken = FmuState(copy.deepcopy(state.state_data))
    break_core(broken.state_data["core"])
    with pytest.raises(InputError, match="fmi2SetFMUstate refused, the instance is unchanged"):
        slave.restore(broken)
    assert slave.core is core
    then_steps_like(slave, twin, 5)


def test_restoring_other_parameters_builds_a_new_core_and_a_refusal_keeps_the_old_one():
    slave = stepped(TorqueModelSlave)
    other = stepped(TorqueModelSlave, parameter_values={**stepped(TorqueModelSlave).parameter_values, "tau_body": 0.7})
    core = slave.core
    broken = FmuState(copy.deepcopy(other.snapshot().state_data))
    broken.state_data["core"]["ticks"] = -1
    with pytest.raises(InputError, match=r"state.ticks = -1 is outside"):
        slave.restore(broken)
    assert slave.core is core and slave.parameter_values["tau_body"] == 0.65
    slave.restore(other.snapshot())
    assert slave.core is not core and slave.parameter_values["tau_body"] == 0.7
    assert slave.core.parameters.tau_body == 0.7
    then_steps_like(slave, other)


def test_inputs_set_after_the_state_are_taken_back():
    slave = stepped(TorqueModelSlave)
    state = slave.snapshot()
    slave.input_values["acc.x"] = 3.0
    slave.restore(state)
    assert slave.input_values == start_inputs()
