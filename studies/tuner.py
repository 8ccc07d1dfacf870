"""Tuning with Optuna, ask-and-tell against the Dask futures.

The Optuna study lives in an RDB storage: `sqlite:///<out>/study.db` by default, any SQLAlchemy URL
with `--storage` (e.g. PostgreSQL for a dashboard on another machine). `optuna-dashboard
sqlite:///<out>/study.db` shows it live. Samplers: TPE (default; multivariate, constant liar for
the trials in flight), CMA-ES, NSGA-II, GP, random. Constraints go through Optuna's mechanism:
each trial's violation of each constraint (<= 0: met) is set with `Trial.set_constraint` before it
is told, and the samplers (and the Pareto front's plot) read them from there.

Trials in flight: two per worker thread of the cluster (engine.parallel_slots). A trial's figures, status and reason
are its user attributes; a complete trial is told its objectives, one whose FMU failed (or that
lacks an objective) is told FAIL.

Resuming: the study is loaded from the storage and the trials count on. A trial that was asked but
not told when the process stopped (Ctrl-C, SIGTERM, or killed: state RUNNING in the storage) is
told FAIL with the user attribute `interrupted` and its parameters are enqueued again: the resumed
study runs it first. So no trial is lost, and none counts twice: the trials done are the COMPLETE
ones and the FAIL ones that are not `interrupted`.
"""

from __future__ import annotations

import math
import time
import warnings
from pathlib import Path

from orchestrator.errors import UserError

from .spec import Study
from .spaces import Range, distributions, fixed_values, round_grid

INTERRUPTED = "interrupted"


def storage_url(study: Study, folder: Path, storage: str | None) -> str:
    return storage or f"sqlite:///{(folder / 'study.db').resolve()}"


def make_sampler(study: Study):
    import optuna

    tuning = study.tuning
    if tuning.sampler == "tpe":
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", optuna.exceptions.ExperimentalWarning)
            return optuna.samplers.TPESampler(seed=tuning.seed, multivariate=True, constant_liar=True)
    if tuning.sampler == "cmaes":
        return optuna.samplers.CmaEsSampler(seed=tuning.seed)
    if tuning.sampler == "nsga2":
        return optuna.samplers.NSGAIISampler(seed=tuning.seed)
    if tuning.sampler == "gp":
        return optuna.samplers.GPSampler(seed=tuning.seed)
    return optuna.samplers.RandomSampler(seed=tuning.seed)


def open_study(study: Study, url: str, fresh: bool = False):
    """The Optuna study named after the study file, created or loaded; `fresh`: deleted first."""
    import optuna

    optuna.logging.set_verbosity(optuna.logging.WARNING)
    directions = [d for _, d in study.goal.objectives]
    if fresh:
        try:
            optuna.delete_study(study_name=study.name, storage=url)
        except KeyError:
            pass
    try:
        optuna_study = optuna.create_study(study_name=study.name, storage=url, sampler=make_sampler(study),
                                           directions=directions, load_if_exists=True)
    except Exception as error:  # noqa: BLE001 - SQLAlchemy's errors for a URL it cannot open
        raise UserError(f"--storage {url}: cannot open the Optuna storage: {error}") from None
    if [d.name.lower() for d in optuna_study.directions] != directions:
        raise UserError(f"{url}: the study {study.name!r} there has directions "
                        f"{[d.name.lower() for d in optuna_study.directions]}, the study file {directions} "
                        "(another study of the same name? give --fresh to start over)")
    recorded = optuna_study.user_attrs.get("digest")
    if recorded is None:
        optuna_study.set_user_attr("digest", study.digest())
        optuna_study.set_user_attr("study_file", str(study.path))
    elif recorded != study.digest():
        raise UserError(f"{url}: the study {study.name!r} there was made from another version of "
                        f"{study.path.name} (its parameters, figures or goal differ): give --fresh to start over")
    return optuna_study


def recover_interrupted(optuna_study) -> list[int]:
    """Trials asked but never told (state RUNNING: the process that asked them stopped): told FAIL as
    interrupted, their parameters enqueued again. The numbers recovered."""
    from optuna.trial import TrialState

    recovered = []
    for trial in optuna_study.get_trials(deepcopy=False, states=(TrialState.RUNNING,)):
        optuna_study._storage.set_trial_user_attr(trial._trial_id, INTERRUPTED, True)
        optuna_study.tell(trial.number, state=TrialState.FAIL)
        if set(trial.params) == set(trial.distributions) and trial.params:
            optuna_study.enqueue_trial(trial.params, user_attrs={"rerun_of": trial.number}, skip_if_exists=False)
        # else: stopped inside ask(), before it had its parameters: it never ran, there is nothing to re-run
        recovered.append(trial.number)
    return recovered


def counted(trial) -> bool:
    """A trial that counts towards the study's trials: finished, and not an interrupted one."""
    from optuna.trial import TrialState

    return trial.state == TrialState.COMPLETE or (trial.state == TrialState.FAIL
                                                  and not trial.user_attrs.get(INTERRUPTED))


def record_of(trial) -> dict | None:
    """A finished Optuna trial as a trial record (its user attributes), None for an interrupted one."""
    attrs = trial.user_attrs
    if "record" not in attrs:
        return None
    return attrs["record"]


def tell(optuna_study, trial, record: dict, study: Study) -> None:
    from optuna.trial import TrialState

    figures = record["figures"]
    trial.set_user_attr("record", record)
    for constraint in study.goal.constraints:
        trial.set_constraint(constraint.text, constraint.violation(figures))
    values = [figures.get(f) for f, _ in study.goal.objectives]
    if record["status"] == "failed" or not all(_finite(v) for v in values):
        optuna_study.tell(trial, state=TrialState.FAIL)
    else:
        optuna_study.tell(trial, [float(v) for v in values])


def _finite(value) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)


def ask(optuna_study, study: Study):
    """A new trial and its overrides: the fixed parameters and the sampled ones, a stepped range's as
    the decimal of its grid point (Optuna's low + k * step is 0.09999999999999999 for 0.1)."""
    trial = optuna_study.ask(distributions(study.spaces))
    params = dict(fixed_values(study.spaces))
    for name, value in trial.params.items():
        space = study.spaces[name]
        params[name] = round_grid(value) if isinstance(space, Range) and space.step is not None \
            and not space.integer else value
    return trial, params


def interrupt(optuna_study, in_flight: dict) -> list[int]:
    """Ctrl-C: every trial in flight told FAIL as interrupted and enqueued again."""
    from optuna.trial import TrialState

    numbers = []
    for trial in in_flight.values():
        trial.set_user_attr(INTERRUPTED, True)
        optuna_study.tell(trial, state=TrialState.FAIL)
        optuna_study.enqueue_trial(trial.params, user_attrs={"rerun_of": trial.number}, skip_if_exists=False)
        numbers.append(trial.number)
    return numbers


def elapsed(since: float) -> str:
    seconds = time.monotonic() - since
    return f"{seconds:.0f} s" if seconds < 120 else f"{seconds / 60:.1f} min"
