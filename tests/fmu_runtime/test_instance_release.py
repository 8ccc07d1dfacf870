"""Instances are freed by reference counting: at fmi2FreeInstance and fmi2Reset, not at some later run
of Python's cyclic garbage collector (a plant's MuJoCo model and data held until then piled up, issue 11)."""

import gc
import json
import subprocess
import sys
import weakref
from pathlib import Path

import pytest

from fmus.fmu_build.builder import components
from fmus.fmu_runtime.slave import ContractSlave, _weakly_bound

ROOT = Path(__file__).resolve().parents[2]


class Owner:
    def __init__(self) -> None:
        self.value = 1.5

    def read(self) -> float:
        return self.value


@pytest.fixture
def no_cyclic_gc():
    gc.collect()
    gc.disable()
    try:
        yield
    finally:
        gc.enable()


def test_a_closure_over_the_instance_reads_through_the_proxy_and_no_longer_holds_it(no_cyclic_gc):
    owner = Owner()
    proxy = weakref.proxy(owner)
    offset = 2.0
    kept = [_weakly_bound(lambda: owner.value + offset, owner, proxy),
            _weakly_bound(lambda v: setattr(owner, "value", v), owner, proxy)]
    getter, setter = kept
    setter(4.0)
    assert owner.value == 4.0 and getter() == 6.0
    owner.value = -1.0                                # read through: a restored state is seen at once
    assert getter() == 1.0
    owner.kept = kept                                 # as self.vars keeps the getters
    alive = weakref.ref(owner)
    del owner, proxy
    assert alive() is None


def test_defaults_and_bound_methods_are_rebound_and_other_functions_kept_as_they_are(no_cyclic_gc):
    owner = Owner()
    proxy = weakref.proxy(owner)

    def by_default(me=owner, scale=3.0):
        return me.value * scale

    unrelated = lambda v=owner.value: v            # noqa: E731 - holds a float, not the instance
    rebound = [_weakly_bound(f, owner, proxy) for f in (by_default, owner.read, unrelated, float)]
    assert rebound[0]() == 4.5 and rebound[0].__defaults__ == (proxy, 3.0) and rebound[0].__name__ == "by_default"
    assert rebound[1]() == 1.5 and rebound[1].__self__ is proxy
    assert rebound[2] is unrelated and rebound[3] is float
    del by_default                                    # the originals held the instance
    owner.kept = rebound
    alive = weakref.ref(owner)
    del owner, proxy
    assert alive() is None


@pytest.mark.parametrize("component", components())
def test_each_wrapper_is_freed_without_the_cyclic_collector(component, no_cyclic_gc):
    module = __import__(f"fmus.{component}.fmu", fromlist=["*"])
    cls = next(obj for obj in vars(module).values() if isinstance(obj, type) and issubclass(obj, ContractSlave)
               and obj is not ContractSlave and obj.__module__ == module.__name__)
    slave = cls(instance_name="release")
    slave.setup_experiment(0.0)
    slave.enter_initialization_mode()
    slave.exit_initialization_mode()
    slave.do_step(0.0, slave.step_size)
    values = [var.getter() for var in slave.vars.values()]     # every getter once
    assert len(values) == len(slave.vars)
    alive = weakref.ref(slave)
    del slave
    assert alive() is None


@pytest.mark.fmu
@pytest.mark.parametrize("component", components())
def test_fmi2_reset_and_fmi2_free_instance_release_the_python_instance(project_fmu, component):
    """Through FMPy and pythonfmu, in a process of its own with the cyclic collector off: after fmi2Reset only
    the new instance is alive, after fmi2FreeInstance none."""
    done = subprocess.run([sys.executable, "-m", "tests.fmi_cycles", "release", str(project_fmu(component))],
                          cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr[-3000:]
    assert json.loads(done.stdout.strip().splitlines()[-1]) == {"after_reset": 1, "after_free": 0}
