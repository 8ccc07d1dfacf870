"""Child process of tests/orchestrator/test_fmu_log.py: two FmuLogs in one process, the newer freed.

    python -m tests.orchestrator.fmu_log_child FMU

Instantiates the FMU with log A, makes and frees log B (with an instance of its own, freed too),
then makes the first instance log an error (fmi2SetReal of NaN into its first input) and prints
{"a": [texts A received], "b_alive": bool} as JSON. A crash here is the test's failure.
"""

from __future__ import annotations

import gc
import json
import math
import sys
import weakref

from fmpy import extract, read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import FMU2Slave

from orchestrator.fmu_log import FmuLog


def instance(md, unzipped: str, name: str, log: FmuLog) -> FMU2Slave:
    slave = FMU2Slave(guid=md.guid, unzipDirectory=unzipped, modelIdentifier=md.coSimulation.modelIdentifier,
                      instanceName=name)
    slave.instantiate(loggingOn=True, callbacks=log.callbacks)
    return slave


def main(fmu: str) -> int:
    md = read_model_description(fmu)
    unzipped = extract(fmu)
    first_input = next(v for v in md.modelVariables if v.causality == "input" and v.type == "Real")
    a = FmuLog(show=None)
    older = instance(md, unzipped, "older", a)
    b = FmuLog(show=None)
    newer = instance(md, unzipped, "newer", b)
    newer.freeInstance()
    b_ref = weakref.ref(b)
    del newer, b
    gc.collect()
    older.setupExperiment(startTime=0.0)
    older.enterInitializationMode()
    try:
        older.setReal([first_input.valueReference], [math.nan])
        status = 0
    except FMICallException as refused:
        status = refused.status
    print(json.dumps({"status": status, "a": [m.text for m in a.messages], "b_alive": b_ref() is not None}))
    older.freeInstance()
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1]))
