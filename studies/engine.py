"""The distributed engine: Dask (`dask.distributed`), nothing of our own.

By default a `LocalCluster` on this machine: one worker process per CPU core, one thread each
(the FMUs' Python code holds the interpreter's lock: threads would wait for each other).
`--scheduler tcp://HOST:PORT` connects to a running cluster instead, whatever started it:

    dask scheduler                                   # prints tcp://HOST:8786
    dask worker tcp://HOST:8786 --nworkers 2 --nthreads 1   # on every machine, as many as it has cores

(dask-jobqueue on a batch system, dask-kubernetes or dask-gateway make the same scheduler). Every
worker must import this project (the same installation, or `pip install` of it) and read the SSP
at the path the client gives (a shared file system, or the same checkout at the same place).

Trials are Dask futures: the scheduler places them, `as_completed` hands back each as it ends, a
trial whose worker dies is run again on another (the scheduler's `allowed-failures`), and a trial
that raised (it should not: run_trial records its trouble) is retried `RETRIES` times. Each worker
process keeps its loaded FMUs between trials (studies/trial.py).
"""

from __future__ import annotations

import contextlib
import logging
import os
import time
import uuid
from typing import Iterator

from orchestrator.errors import UserError

RETRIES = 1


def local_workers() -> int:
    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)


@contextlib.contextmanager
def client(scheduler: str | None = None, workers: int | None = None) -> Iterator[object]:
    """A Dask client: of the cluster at `scheduler`, else of a new LocalCluster with `workers`
    single-threaded worker processes (default: one per core), closed on leaving."""
    from distributed import Client, LocalCluster

    logging.getLogger("distributed").setLevel(logging.ERROR)     # a killed worker is the scheduler's business
    if scheduler is not None:
        try:
            dask_client = Client(scheduler, timeout="20s")
        except (OSError, TimeoutError) as error:
            raise UserError(f"--scheduler {scheduler}: no Dask scheduler answers there ({error})") from None
        except ValueError as error:
            raise UserError(f"--scheduler {scheduler}: not a scheduler address ({error})") from None
        try:
            yield dask_client
        finally:
            dask_client.close()
        return
    count = workers or local_workers()
    if count < 1:
        raise UserError(f"--workers {count}: at least one worker")
    cluster = LocalCluster(n_workers=count, threads_per_worker=1, processes=True, dashboard_address=None,
                           silence_logs=logging.ERROR)
    try:
        dask_client = Client(cluster)
        try:
            yield dask_client
        finally:
            dask_client.close()
    finally:
        cluster.close()


IN_FLIGHT_PER_THREAD = 2


def parallel_slots(dask_client) -> int:
    """How many trials a tuner keeps in flight: two per worker thread of the cluster (waiting for one
    worker), so that a worker that finishes has the next trial queued instead of waiting for the
    tuner to tell and ask (in the first studies, 16-18 % of the workers' time went so)."""
    threads = sum(dask_client.nthreads().values())
    if threads == 0:
        dask_client.wait_for_workers(1, timeout=60)
        threads = sum(dask_client.nthreads().values())
    return IN_FLIGHT_PER_THREAD * max(threads, 1)


def submit(dask_client, request):
    """One trial as a future, named after its study and number (a worker's log says which)."""
    from .trial import run_trial

    key = f"{request.study}-trial-{request.number}-{uuid.uuid4().hex[:8]}"      # unique on a shared scheduler
    return dask_client.submit(run_trial, request, key=key, pure=False,
                              retries=RETRIES)


POLL = 0.2         # s between two looks for a signal while waiting for trials


def finished(futures: list, stop) -> list:
    """The futures that are done, waiting until one is or `stop()` says so (then possibly none)."""
    from distributed import wait

    while True:
        try:
            done, _ = wait(futures, timeout=POLL, return_when="FIRST_COMPLETED")
            return list(done)
        except TimeoutError:
            if stop():
                return []


def as_they_finish(futures: list, stop):
    """Each future as it finishes (Dask's `as_completed`), looking for `stop()` in between; when it
    says so, raises orchestrator.interrupts.Interrupted with its signal."""
    from distributed import as_completed

    from orchestrator.interrupts import Interrupted

    pending = as_completed(futures)
    while not pending.is_empty():
        batch = pending.next_batch(block=False)
        if batch:
            yield from batch
        elif stop():
            raise Interrupted(stop())
        else:
            time.sleep(POLL)
    if stop():
        raise Interrupted(stop())
