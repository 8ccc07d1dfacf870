"""Cost of saving and restoring each FMU's state (fmi2GetFMUstate + fmi2SetFMUstate), and of
serialising it, on this machine.

    python benchmarks/fmu_state.py [--fmus build/fmus] [--repeat 200] [--only NAME ...]

Each FMU is driven through FMPy's FMU2Slave as a master drives it: instantiated, initialised
with its start values (the plant in the kick-ready pose with the ball), stepped 50 times
(10 ms), then, repeatedly: get + set + free of the state (what a rollback or a reused FMU
costs), and serialise + deserialise + set + free (what a state file costs), with the bytes'
length. Median and 10th percentile of single repetitions, in microseconds.

Measured on the 2-CPU development machine (shared, so +-10 %), medians of three runs of 300
repetitions, before (pickle of deep copies) and after (plain data, fmus/README.md "FMU state"):

    FMU               get+set+free (us)      ser+deser+set (us)      bytes
                      before    after        before    after         before   after
    arm_passthrough     14.6     14.7          20.0     65.9            195     496
    kick_generator     634.2     37.5         749.1     89.9         201830    1536
    nao_plant           92.9     84.5         162.1    205.9           4597    5464
    pid_antiwindup      47.3     22.2          54.2     69.1            730     960
    torque_model      9665.9    112.1       13451.6    298.7           8515    5000

Before, the torque model's deep copy rebuilt its Pinocchio model from nao.xml and the kick
generator's copied its whole target table; now both hold only their memories. Serialising
now writes and checks a header, JSON and buffers, and the shim asks the Python side once more
whether it accepted the bytes: a file costs more, a rollback in memory does not.
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time
from pathlib import Path

_CLONE = Path(__file__).resolve().parents[1]
if (_CLONE / "orchestrator").is_dir() and str(_CLONE) not in sys.path:   # run by path in a clone
    sys.path.insert(0, str(_CLONE))

FMUS = ("arm_passthrough", "kick_generator", "nao_plant", "pid_antiwindup", "torque_model")
START = {"nao_plant": {"initial_pose": "kick-ready", "ball.enabled": True}}


def _micros(samples: list[float]) -> dict[str, float]:
    ordered = sorted(samples)
    return {"median_us": statistics.median(ordered) * 1e6, "p10_us": ordered[len(ordered) // 10] * 1e6}


def measure(path: Path, repeat: int, steps: int = 50) -> dict:
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave

    description = read_model_description(str(path))
    variables = {v.name: v for v in description.modelVariables}
    slave = FMU2Slave(guid=description.guid, unzipDirectory=extract(str(path)),
                      modelIdentifier=description.coSimulation.modelIdentifier, instanceName="bench")
    slave.instantiate()
    slave.setupExperiment(startTime=0.0)
    slave.enterInitializationMode()
    for name, value in START.get(description.coSimulation.modelIdentifier, {}).items():
        vr = [variables[name].valueReference]
        {"Boolean": slave.setBoolean, "String": slave.setString}[variables[name].type](vr, [value])
    slave.exitInitializationMode()
    for k in range(steps):
        slave.doStep(k * 0.01, 0.01)

    get_set, round_trip = [], []
    size = 0
    for _ in range(repeat + 10):
        start = time.perf_counter()
        state = slave.getFMUstate()
        slave.setFMUstate(state)
        slave.freeFMUstate(state)
        get_set.append(time.perf_counter() - start)
    state = slave.getFMUstate()
    for _ in range(repeat + 10):
        start = time.perf_counter()
        blob = slave.serializeFMUstate(state)
        restored = slave.deSerializeFMUstate(blob)
        slave.setFMUstate(restored)
        slave.freeFMUstate(restored)
        round_trip.append(time.perf_counter() - start)
        size = len(blob)
    slave.freeFMUstate(state)
    slave.terminate()
    slave.freeInstance()
    return {"get_set_free": _micros(get_set[10:]), "serialise_deserialise_set": _micros(round_trip[10:]),
            "serialised_bytes": size}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--fmus", type=Path, default=Path("build/fmus"), help="folder of the built FMUs")
    parser.add_argument("--repeat", type=int, default=200)
    parser.add_argument("--only", nargs="*", default=list(FMUS))
    parser.add_argument("--json", action="store_true", help="print the figures as JSON")
    args = parser.parse_args(argv)
    results = {name: measure(args.fmus / f"{name}.fmu", args.repeat) for name in args.only}
    if args.json:
        print(json.dumps(results, indent=2))
        return 0
    print(f"{'FMU':16} {'get+set+free (us)':>18} {'ser+deser+set (us)':>19} {'bytes':>8}")
    for name, r in results.items():
        print(f"{name:16} {r['get_set_free']['median_us']:18.1f} "
              f"{r['serialise_deserialise_set']['median_us']:19.1f} {r['serialised_bytes']:8d}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
