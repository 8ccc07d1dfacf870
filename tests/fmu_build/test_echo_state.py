"""The echo test core's state (core protocol: get_state/set_state), through its wrapper in-process."""

import importlib
import sys

import pytest

from tests.conftest import make_echo_package
from tests.state_helpers import check_core_state, check_refusals


@pytest.fixture(scope="module")
def echo_module(tmp_path_factory):
    root = tmp_path_factory.mktemp("echo_state_src")
    make_echo_package(root, "echo_state_pkg")
    sys.path.insert(0, str(root))
    yield importlib.import_module("echo_state_pkg.echo.fmu")
    sys.path.remove(str(root))


def wrapped(module, gain):
    def make():
        slave = module.EchoSlave(instance_name="echo", resources=None)
        slave.gain = gain
        slave.setup_experiment(0.0)
        slave.enter_initialization_mode()
        slave.exit_initialization_mode()
        return slave.core, slave
    return make


def test_echo_core_state(echo_module):
    slaves = {}

    def make():
        core, slave = wrapped(echo_module, 3.0)()
        slaves[id(core)] = slave
        return core

    def drive(core, k):
        slave = slaves[id(core)]
        slave.core = core
        slave.u = 0.5 * k
        slave.step(0.01 * k, 0.01)        # the wrapper's step alone: the core is driven from tick k
        return [core.y, core.steps]

    saved = check_core_state(make, drive, 3, 4)
    assert saved == {"gain": 3.0, "y": 3.0, "steps": 3}
    check_refusals(make, drive, 2, [
        (lambda s: s.update(gain=2.0), r"state.gain = 2.0 is not 3.0"),
        (lambda s: s.update(steps=-1), r"state.steps = -1 is outside"),
    ])
