"""Cost of one fmi2DoStep of each FMU alone, through FMPy's FMU2Slave, on this machine.

    python benchmarks/fmu_step.py [--fmus build/fmus] [--steps 400] [--repeats 5] [NAME ...]

Each FMU is instantiated, initialised (start values, the plant in the kick-ready pose with
the ball) and stepped from t = 0 in 10 ms steps with constant inputs (their start values;
the PID enabled, with a ZMP ahead of its dead zone so that it integrates). Timed: the
fmi2DoStep call alone, as a master makes it (ctypes, the status shim, pythonfmu, the
wrapper's checks and the core). Printed: the median of single steps after a warm-up, per
FMU, as the median over `--repeats` fresh instances (the machine may be shared).
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from tests.fmi_harness import Instance, LoadedFmu  # noqa: E402

NAMES = ("nao_plant", "kick_generator", "torque_model", "pid_antiwindup", "arm_passthrough")
SETUP = {"nao_plant": {"initial_pose": "kick-ready", "ball.enabled": True},
         "pid_antiwindup": {"enable": True, "zmp": 0.05}}
STEP = 0.01


def step_costs(fmu: LoadedFmu, name: str, steps: int, warmup: int = 50) -> list[float]:
    inst = Instance(fmu, f"bench_{name}").initialize(**SETUP.get(name, {}))
    do_step = inst.slave.fmi2DoStep
    component = inst.slave.component
    costs = []
    for k in range(warmup + steps):
        started = time.perf_counter()
        status = do_step(component, k * STEP, STEP, 1)
        costs.append(time.perf_counter() - started)
        if status != 0:
            raise RuntimeError(f"{name}: fmi2DoStep at t = {k * STEP} s returned {status}: {inst.messages[-1:]}")
    inst.slave.terminate()
    inst.slave.fmi2FreeInstance(component)
    return costs[warmup:]


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("names", nargs="*", default=list(NAMES))
    parser.add_argument("--fmus", type=Path, default=Path("build/fmus"))
    parser.add_argument("--steps", type=int, default=400)
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args(argv)
    figures = {}
    for name in args.names:
        fmu = LoadedFmu.load(args.fmus / f"{name}.fmu")
        medians = [statistics.median(step_costs(fmu, name, args.steps)) for _ in range(args.repeats)]
        figures[name] = {"us_per_step": round(statistics.median(medians) * 1e6, 1),
                         "range_us": [round(min(medians) * 1e6, 1), round(max(medians) * 1e6, 1)]}
        print(f"{name:16s} {figures[name]['us_per_step']:9.1f} us per fmi2DoStep  "
              f"(medians of {args.repeats} instances: {figures[name]['range_us'][0]}-{figures[name]['range_us'][1]})")
    print("BENCH_RESULT " + json.dumps(figures))


if __name__ == "__main__":
    main()
