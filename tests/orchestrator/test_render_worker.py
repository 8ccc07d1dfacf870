"""The plant's video renderer (fmus/nao_plant/render_worker.py) ends with `naokick run`, however that
ends: SIGTERM and Ctrl-C stop the run cleanly, SIGKILL leaves no orphan rendering on (slow)."""

from __future__ import annotations

import signal
import time

import pytest

from fmus.fmu_build.builder import build_all
from orchestrator.project_ssp import build_project_ssp

from .processes import children, data_rows, is_running, naokick, signal_group, the_error_line, wait_for

pytestmark = [pytest.mark.slow, pytest.mark.fmu]
GONE_WITHIN = 1.0        # s after the signal


@pytest.fixture(scope="module")
def project_ssp(tmp_path_factory):
    folder = tmp_path_factory.mktemp("render_worker_ssp")
    build_all(folder / "fmus")
    return build_project_ssp(folder / "nao_kick.ssp", fmu_dir=folder / "fmus")[0]


def start_rendering(project_ssp, out):
    """`naokick run` with its video, a minute of simulated time; once it has stepped 4 s, far ahead of the
    renderer (the pipe to it is full of frames to render): (process, worker pid)."""
    process = naokick("run", "--ssp", str(project_ssp), "--out", str(out), "--quiet", "--no-plots",
                      "--stop-time", "60")
    try:
        workers = wait_for(lambda: children(process.pid, "render_worker") or process.poll() is not None, 180,
                           "the plant starts its render worker")
        assert process.poll() is None, process.communicate()
        wait_for(lambda: data_rows(out / "results.csv") > 400, 120, "the run steps")
    except BaseException:
        process.kill()
        raise
    assert len(workers) == 1
    return process, workers[0]


def gone_after(worker: int, sent: float) -> float:
    wait_for(lambda: not is_running(worker), 10 * GONE_WITHIN, f"render worker {worker} ends", poll=0.01)
    return time.monotonic() - sent


@pytest.mark.parametrize("how, status", [("SIGTERM", 143), ("SIGINT to the group", 130)])
def test_a_stopped_run_ends_its_render_worker_at_once(project_ssp, tmp_path, how, status):
    process, worker = start_rendering(project_ssp, tmp_path / "out")
    sent = time.monotonic()
    if how == "SIGTERM":
        process.send_signal(signal.SIGTERM)
    else:
        signal_group(process, signal.SIGINT)          # a terminal's Ctrl-C
    try:
        assert gone_after(worker, sent) < GONE_WITHIN
        _, err = process.communicate(timeout=60)
    finally:
        process.kill()
    assert process.returncode == status, err
    # the renderer was not killed under the plant: the run stopped as interrupted, not as failed
    assert the_error_line(err).startswith(f"naokick run: interrupted by {how.split()[0]} at t = ")


def test_a_killed_run_leaves_no_render_worker(project_ssp, tmp_path):
    process, worker = start_rendering(project_ssp, tmp_path / "out")
    sent = time.monotonic()
    process.kill()
    process.wait()
    assert gone_after(worker, sent) < GONE_WITHIN
