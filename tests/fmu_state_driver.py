"""Drive a project FMU the same way in any process, for the FMU-state tests (and as their script).

Inputs are a function of the step number alone (each input near its start value, inside its
range; Booleans toggling), outputs are recorded exactly (floats as repr). As a script it is the
two processes of the cross-process round trip; each extracts the FMUs into a folder of its own,
deleted when it ends:

    python -m tests.fmu_state_driver save OUT FMU...   # non-default parameters, step, state -> OUT/<id>.state,
                                                       # inputs at the state and the next outputs -> OUT/<id>.json
    python -m tests.fmu_state_driver load OUT FMU...   # default parameters, OUT/<id>.state, the same steps
                                                       # -> OUT/<id>.loaded.json
"""

from __future__ import annotations

import json
import math
import sys
import tempfile
from pathlib import Path

from tests.fmi_harness import Instance, LoadedFmu

DT = 0.01
# parameters of the first process, the second starts from the defaults: the state brings them
PARAMETERS = {
    "nao_plant": {"initial_pose": "kick-ready", "ball.enabled": True, "seed": 3, "sensor.fsr_noise": 0.01,
                  "sensor.acc_noise": 0.05, "sensor.fsr_dropout_rate": 2.0, "sensor.fsr_dropout_duration": 0.05},
    "kick_generator": {"windup_hold": 0.1, "kick_duration": 0.03},
    "torque_model": {"tau_body": 0.7, "rigid_body_base": "imu"},
    "pid_antiwindup": {"K_P": 0.2, "T_n": 0.05, "T_v": 0.008},
    "arm_passthrough": {},
    "balance_controller": {"cop_front": 0.03, "admittance_gain": 80.0},
    "push_source": {"start_time": 0.1, "duration": 0.05, "force_x": 12.0, "force_y": -3.0},
}
STEPS_BEFORE = {"kick_generator": 195}     # into the kick; the others from their start
STEPS_DEFAULT = 25
STEPS_AFTER = 20


def identifier(fmu: LoadedFmu) -> str:
    return fmu.description.coSimulation.modelIdentifier


def variables(fmu: LoadedFmu, causality: str) -> list:
    return [v for v in fmu.description.modelVariables if v.causality == causality]


def inputs_at(fmu: LoadedFmu, k: int) -> dict:
    values = {}
    for i, v in enumerate(variables(fmu, "input")):
        if v.type == "Boolean":
            values[v.name] = (k // 5 + i) % 2 == 0
        elif v.type == "Integer":
            values[v.name] = min(int(v.start) + (k // 5 + i) % 2, int(v.max))
        else:
            value = float(v.start) + 0.01 * (1.0 + math.sin(0.3 * k + i))
            low = -math.inf if v.min is None else float(v.min)
            high = math.inf if v.max is None else float(v.max)
            values[v.name] = min(max(value, low), high)
    return values


def exact(values: list) -> list:
    return [repr(v) if isinstance(v, float) else v for v in values]


def inputs_now(inst: Instance) -> list:
    return exact(inst.get(*[v.name for v in variables(inst.fmu, "input")]))


def outputs_now(inst: Instance) -> list:
    return exact(inst.get(*[v.name for v in variables(inst.fmu, "output")]))


def step(inst: Instance, k: int) -> list:
    inst.set(**inputs_at(inst.fmu, k))
    inst.slave.doStep(k * DT, DT)
    return outputs_now(inst)


def steps_before(fmu: LoadedFmu) -> int:
    return STEPS_BEFORE.get(identifier(fmu), STEPS_DEFAULT)


def started(fmu: LoadedFmu, name: str, parameters: dict | None = None) -> Instance:
    """Initialised with `parameters` (default: the first process's) and stepped to the state."""
    inst = Instance(fmu, name).initialize(**(PARAMETERS[identifier(fmu)] if parameters is None else parameters))
    for k in range(steps_before(fmu)):
        step(inst, k)
    return inst


def save(out: Path, fmu_paths: list[str]) -> None:
    with tempfile.TemporaryDirectory(prefix="fmu_state_save_") as folder:
        for path in fmu_paths:
            fmu = LoadedFmu.load(Path(path), Path(folder) / Path(path).stem)
            inst = started(fmu, "saver")
            k = steps_before(fmu)
            state = inst.slave.getFMUstate()
            (out / f"{identifier(fmu)}.state").write_bytes(inst.slave.serializeFMUstate(state))
            record = {"inputs": inputs_now(inst), "outputs": [step(inst, j) for j in range(k, k + STEPS_AFTER)]}
            (out / f"{identifier(fmu)}.json").write_text(json.dumps(record))


def load(out: Path, fmu_paths: list[str]) -> None:
    with tempfile.TemporaryDirectory(prefix="fmu_state_load_") as folder:
        for path in fmu_paths:
            fmu = LoadedFmu.load(Path(path), Path(folder) / Path(path).stem)
            inst = Instance(fmu, "loader").initialize()
            k = steps_before(fmu)
            state = inst.slave.deSerializeFMUstate((out / f"{identifier(fmu)}.state").read_bytes())
            inst.slave.setFMUstate(state)
            record = {"inputs": inputs_now(inst), "outputs": [step(inst, j) for j in range(k, k + STEPS_AFTER)]}
            (out / f"{identifier(fmu)}.loaded.json").write_text(json.dumps(record))


if __name__ == "__main__":
    mode, out, *paths = sys.argv[1:]
    {"save": save, "load": load}[mode](Path(out), paths)
