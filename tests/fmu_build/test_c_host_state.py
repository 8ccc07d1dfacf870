"""A state file written by one run of a host that is not Python continues bit for bit in the next
run, with the FMU unpacked elsewhere (what fmusim's --final-fmu-state-file and
--initial-fmu-state-file do). The host is tests/fmu_build/c_host.c, in a clean environment."""

from __future__ import annotations

import shutil

import pytest
from fmpy import read_model_description

from fmus.fmu_build.builder import components

from . import c_host
from .c_host import clean_environment, outputs, read_rows, unpacked, watch_calls

pytestmark = [pytest.mark.fmu, pytest.mark.slow]
BEFORE, AFTER = 25, 15
# set during initialisation in both runs: what makes each FMU's next steps depend on its state
SETTINGS = {
    "nao_plant": {"seed": 4, "sensor.fsr_noise": 0.01, "sensor.acc_noise": 0.05, "sensor.gyro_noise": 0.01},
    "pid_antiwindup": {"K_P": 0.2, "T_n": 0.05, "zmp": 0.07, "enable": True},
    "torque_model": {"acc.x": 0.4, "q.LShoulderPitch": 1.0, "fsr.L.FL": 0.3},
    "arm_passthrough": {"u_ff": 1.2},
    "kick_generator": {"stand_duration": 0.0},
    "push_source": {"start_time": 0.1, "duration": 0.3, "force_x": 15.0, "force_y": -4.0},
    "balance_controller": {"cop_front": 0.03, "phase": 2, "fsr.L.FL": 2.0, "fsr.L.FR": 2.0, "com.x": 0.05},
}


def set_calls(fmu_dir, values: dict) -> list[str]:
    variables = {v.name: v for v in read_model_description(str(fmu_dir / "modelDescription.xml")).modelVariables}
    calls = []
    for name, value in values.items():
        kind = c_host.TYPES[variables[name].type]
        text = str(int(value)) if kind == "boolean" else repr(value)
        calls.append(f"set-{kind}={variables[name].valueReference}:{text}")
    return calls


@pytest.fixture(scope="module")
def host(tmp_path_factory):
    return c_host.compile_c_host(tmp_path_factory.mktemp("c_host_state"))


@pytest.mark.parametrize("name", components())
def test_a_state_file_of_one_run_continues_in_the_next(host, project_fmu, tmp_path, name):
    fmu = project_fmu(name)
    env = clean_environment(tmp_path)
    state = tmp_path / f"{name}.state"
    first_dir = unpacked(fmu, tmp_path / "first")
    variables = outputs(first_dir)
    start = ["instantiate", "setup", "enter", *set_calls(first_dir, SETTINGS[name]), "exit"]
    first = c_host.run(host, first_dir, [*start, f"step={BEFORE}", f"save-state={state}", *watch_calls(variables),
                                         f"step={AFTER}", "terminate", "free"], env)
    assert first.returncode == 0, first.stderr[-3000:]
    shutil.rmtree(tmp_path / "first")                 # nothing of the first run's folder is left

    second_dir = unpacked(fmu, tmp_path / "second")
    t = BEFORE * 0.01
    second = c_host.run(host, second_dir, ["instantiate", f"setup={t!r}", "enter", "exit", f"load-state={state}",
                                           *watch_calls(variables), f"step={AFTER}", "terminate", "free"], env)
    assert second.returncode == 0, second.stderr[-3000:]
    expected, got = read_rows(first.stdout, variables), read_rows(second.stdout, variables)
    del expected["time"], got["time"]                 # the host's own clock: 0 + 26 h against 0.25 + h
    assert got == expected
