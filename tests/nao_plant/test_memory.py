"""nao_plant's memory stays flat over instantiate/free cycles in one host process (issue 11)."""

import json
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
MIB_ALLOWED_FROM_200_TO_1000 = 2.0

pytestmark = [pytest.mark.fmu, pytest.mark.slow]


def test_resident_memory_grows_less_than_2_mib_from_cycle_200_to_1000(plant_fmu_path):
    """Each cycle: fmi2Instantiate, setup, initialisation, 3 steps, fmi2Terminate, fmi2FreeInstance, through
    FMPy, in a fresh process. Before the fix every freed plant kept its MuJoCo model and data (17 MiB
    allocated) until Python's cyclic collector ran, and the model compiled per plant left the heap
    fragmenting: 26-73 MiB more from cycle 200 to 1000. What remains, 1.0 MiB, is pythonfmu 0.7.0's own
    (fmus/nao_plant/README.md, "State, instances, errors")."""
    done = subprocess.run([sys.executable, "-m", "tests.fmi_cycles", "rss", str(plant_fmu_path),
                           "--cycles", "1000", "--at", "200", "1000", "--steps", "3"],
                          cwd=ROOT, capture_output=True, text=True, timeout=1800)
    assert done.returncode == 0, done.stderr[-3000:]
    rss = json.loads(done.stdout.strip().splitlines()[-1])
    growth = rss["1000"] - rss["200"]
    assert growth < MIB_ALLOWED_FROM_200_TO_1000, f"VmRSS {rss['200']:.1f} MiB at cycle 200, " \
                                                  f"{rss['1000']:.1f} MiB at cycle 1000"
