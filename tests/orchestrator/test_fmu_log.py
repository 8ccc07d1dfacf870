"""orchestrator/fmu_log.py: each instance's messages reach its own log, whatever logs came and went."""

import json
import subprocess
import sys
from pathlib import Path

import pytest

from orchestrator.fmu_log import FmuLog, _unformat

ROOT = Path(__file__).resolve().parents[2]


@pytest.mark.fmu
def test_a_freed_newer_log_neither_crashes_nor_steals_an_older_instances_messages(project_fmu):
    """FMPy's logger proxy kept the newest log's callback in one C pointer: after that log was freed,
    the older instance's next message called freed memory (SIGSEGV in a study's kick_stop_time)."""
    done = subprocess.run([sys.executable, "-m", "tests.orchestrator.fmu_log_child",
                           str(project_fmu("arm_passthrough"))], cwd=ROOT, capture_output=True, text=True,
                          timeout=120)
    assert done.returncode == 0, f"child ended with {done.returncode}: {done.stderr[-2000:]}"
    report = json.loads(done.stdout.strip().splitlines()[-1])
    assert report["b_alive"] is False
    assert report["status"] == 3                      # fmi2Error
    assert any("'older'" in text and "= nan" in text for text in report["a"]), report["a"]


def test_a_message_is_the_format_string_printed_without_arguments():
    log = FmuLog(show=None)
    log._receive(None, b"i", 3, b"logStatusError", b"K_P = 100%% of its range; 50%% more")
    assert log.messages[-1].text == "K_P = 100% of its range; 50% more"
    assert _unformat("no percent") == "no percent"
    assert _unformat("%%%%") == "%%"
