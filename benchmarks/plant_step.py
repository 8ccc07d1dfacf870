"""Cost of one 10 ms step of the NAO plant, and its real-time factor, on this machine.

    python benchmarks/plant_step.py [--steps 1000]

Core: `NaoPlant.step_vector` (the array path the FMU uses) and `NaoPlant.step` (the dict of
the core protocol). FMU: through FMPy's FMU2Slave as a master drives it, per step
fmi2SetReal of the 23 q_ref, fmi2DoStep, fmi2GetReal of all Real outputs and fmi2GetBoolean
of `fallen`. Two motions: standing still (servo targets reached: one mj_step call per
communication step) and arms swinging 0.3 rad at 1 Hz (the rate limiter moves the targets
every physics step). Median of single steps after a warm-up; RTF = 10 ms / median.
"""

from __future__ import annotations

import argparse
import math
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

_CLONE = Path(__file__).resolve().parents[1]
if (_CLONE / "orchestrator").is_dir() and str(_CLONE) not in sys.path:   # run by path in a clone
    sys.path.insert(0, str(_CLONE))

from fmus.nao_description import robot  # noqa: E402
from fmus.nao_plant.core import INPUT_NAMES, OUTPUT_NAMES, NaoPlant  # noqa: E402

STEP = 0.01
STAND = robot.keyframe_pose("stand")
STAND_VECTOR = np.array([STAND[n.split(".", 1)[1]] for n in INPUT_NAMES])
ARMS = [INPUT_NAMES.index(f"q_ref.{j}ShoulderPitch") for j in "LR"]


def q_ref(motion: str, t: float) -> np.ndarray:
    q = STAND_VECTOR.copy()
    if motion == "arms":
        q[ARMS] += 0.3 * math.sin(2.0 * math.pi * t)
    return q


def time_steps(step, motion: str, steps: int, warmup: int = 50) -> list[float]:
    costs = []
    for k in range(warmup + steps):
        q = q_ref(motion, k * STEP)
        start = time.perf_counter()
        step(q)
        if k >= warmup:
            costs.append(time.perf_counter() - start)
    return costs


def core_vector(motion: str, steps: int) -> list[float]:
    plant = NaoPlant()
    return time_steps(plant.step_vector, motion, steps)


def core_dict(motion: str, steps: int) -> list[float]:
    plant = NaoPlant()

    def step(q):
        plant.step(dict(zip(INPUT_NAMES, q.tolist())))
        plant.outputs()

    return time_steps(step, motion, steps)


def fmu(path: Path, motion: str, steps: int) -> list[float]:
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave

    description = read_model_description(str(path))
    vr = {v.name: v.valueReference for v in description.modelVariables}
    slave = FMU2Slave(guid=description.guid, unzipDirectory=extract(str(path)),
                      modelIdentifier=description.coSimulation.modelIdentifier, instanceName="bench")
    slave.instantiate()
    slave.setupExperiment(startTime=0.0)
    slave.enterInitializationMode()
    slave.exitInitializationMode()
    inputs = [vr[n] for n in INPUT_NAMES]
    reals = [vr[n] for n in OUTPUT_NAMES if n != "fallen"]
    fallen = [vr["fallen"]]
    clock = [0.0]

    def step(q):
        slave.setReal(inputs, q.tolist())
        slave.doStep(clock[0], STEP)
        clock[0] += STEP
        slave.getReal(reals)
        slave.getBoolean(fallen)

    try:
        return time_steps(step, motion, steps)
    finally:
        slave.terminate()
        slave.freeInstance()


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=1000)
    args = parser.parse_args(argv)

    from fmus.fmu_build.builder import build_fmu

    with tempfile.TemporaryDirectory() as tmp:
        path = build_fmu("nao_plant", Path(tmp) / "fmus").path
        rows = []
        for motion in ("stand", "arms"):
            for name, run in (("core step_vector", core_vector), ("core step + outputs (dicts)", core_dict),
                              ("FMU via FMPy (set, doStep, get)", lambda m, n: fmu(path, m, n))):
                costs = run(motion, args.steps)
                rows.append((motion, name, statistics.median(costs), float(np.percentile(costs, 90))))

    print(f"nao_plant: one {STEP * 1000:.0f} ms step, {args.steps} steps each (median, 90th percentile)")
    print(f"{'motion':7} {'path':34} {'median ms':>10} {'p90 ms':>8} {'RTF':>7}")
    for motion, name, median, p90 in rows:
        print(f"{motion:7} {name:34} {median * 1e3:10.3f} {p90 * 1e3:8.3f} {STEP / median:7.1f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
