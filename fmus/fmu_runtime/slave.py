"""`ContractSlave`: the base of the project's four FMU wrappers (on pythonfmu's Fmi2Slave).

A wrapper declares its variables with units and ranges, builds its core in `configure()`
from the parameters, and delegates `step()`. This base adds what pythonfmu lacks:

- units, ranges and descriptions for the model description (read by fmus/fmu_build);
- input checks: NaN, infinity or a value outside [min, max] is refused (nothing of that
  fmi2Set call is applied) with a message naming the variable and the value;
- fixed parameters refused after initialisation;
- errors that leave the instance alive: pythonfmu releases the Python instance on any
  exception (later calls would use freed memory), so no exception leaves an FMI entry
  point here. An error is logged with the marker of `errors.py`; the status shim
  (fmus/fmu_build/status_shim.c) sees it and returns fmi2Error for that call;
- FMU state as plain data (fmu_state.py): parameters, inputs, the core's `get_state()` and
  the wrapper's flags, under a header naming the FMU; restored transactionally, serialised
  without pickle (state_codec.py);
- a fast path for fmi2Get/Set*: the getters and setters, types and checks of a list of value
  references are looked up once (a master passes the same list every step) and the values
  are checked in one comparison each. Anything the fast path does not accept (an unknown
  reference, a wrong type, a value outside its range, NaN, a fixed parameter after
  initialisation, outputs before the core is built) goes the per-value way below, so every
  check and every error message is the same.

Outside an FMU (a test calling the wrapper directly), errors are raised as usual.
"""

from __future__ import annotations

import json
import math
import sys
import traceback
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, ClassVar, Optional

from pythonfmu import Boolean, Fmi2Causality, Fmi2Slave, Fmi2Variability, Integer, Real, String
from pythonfmu.enums import Fmi2Status

from .errors import ERROR_MARKER, FmuError, InputError, StepError
from .fmu_state import FmuStateSupport, build_identity
from .units import check_unit

_CAUSALITY = {c.name: c for c in Fmi2Causality}
_VARIABILITY = {v.name: v for v in Fmi2Variability}
_CONVERT = {Real: float, Integer: int, Boolean: bool, String: str}   # as Fmi2Slave.get_* converts
_LARGEST = sys.float_info.max
_PLAN_LIMIT = 256          # value-reference lists remembered per instance (a master uses a handful)


@dataclass(frozen=True)
class _SetPlan:
    """What an fmi2Set<Type> call with one list of value references needs: its setters, and the
    bounds every value must lie in to pass `ContractSlave._check` without a second look."""

    setters: tuple
    low: Optional[tuple]          # per value; None: the type has no range check (Boolean, String)
    high: Optional[tuple]
    choices: Optional[tuple]      # per value, a tuple of allowed strings or None; None: no String choices
    parameters: bool              # a parameter among them: the core must be rebuilt
    fixed: bool                   # a fixed parameter among them (refused after initialisation)


def _bounds(kind, info: "VariableInfo") -> tuple[float, float]:
    """[low, high] such that `low <= value <= high` holds only for values `_check` accepts.
    For Reals both lie within the finite floats, so NaN and infinities fall outside."""
    if kind is Real:
        low = -_LARGEST if info.min is None else max(info.min, -_LARGEST)
        high = _LARGEST if info.max is None else min(info.max, _LARGEST)
        return low, high
    return (-math.inf if info.min is None else info.min), (math.inf if info.max is None else info.max)


@dataclass
class VariableInfo:
    """What the model description and the input checks need beyond pythonfmu's variable."""

    unit: Optional[str] = None
    min: Optional[float] = None
    max: Optional[float] = None
    start: Any = None
    choices: Optional[tuple[str, ...]] = None


def _status_shim_present(resources: str | None) -> bool:
    """True inside an FMU built with the status shim (see fmus/fmu_build/builder.py)."""
    if not resources:
        return False
    try:
        return bool(json.loads((Path(resources) / "build_info.json").read_text())["status_shim"])
    except (OSError, KeyError, ValueError):
        return False


class ContractSlave(FmuStateSupport, Fmi2Slave):
    # --- FMU facts the builder reads (override in each wrapper) -------------------------
    model_identifier: ClassVar[str] = ""
    description: ClassVar[str] = ""
    bundle: ClassVar[tuple[str, ...]] = ()            # other fmus/ subpackages the core imports
    requirements: ClassVar[tuple[str, ...]] = ()    # pip lines for resources/requirements.txt
    not_bundled: ClassVar[tuple[str, ...]] = ()     # the component's tool modules the FMU never runs
    can_get_and_set_state: ClassVar[bool] = True
    variable_step: ClassVar[bool] = False           # canHandleVariableCommunicationStepSize
    step_size: ClassVar[float] = 0.01               # default experiment step (s)
    stop_time: ClassVar[float] = 5.0                # default experiment stop time (s)

    def __init__(self, **kwargs) -> None:
        super().__init__(**kwargs)
        self.modelName = self.model_identifier or type(self).__name__
        self.info: dict[int, VariableInfo] = {}
        self._causality: dict[int, str] = {}
        self._fixed: set[int] = set()
        self.core: Any = None
        self._configured = False     # core built from the current parameters
        self._initialized = False    # exitInitializationMode done
        self._errors_by_log = _status_shim_present(kwargs.get("resources"))
        self._identity = build_identity(self.model_identifier, kwargs.get("resources"))   # FMU state header
        self._raw_getters: dict[int, Callable[[], Any]] = {}     # outputs: without the configure-on-read wrapper
        self._get_plans: dict[tuple, tuple] = {}
        self._set_plans: dict[tuple, _SetPlan] = {}

    # --- declaring variables --------------------------------------------------------------
    def add_real(self, name: str, causality: str, description: str, *, unit: str | None = None,
                 start: float | None = None, min: float | None = None, max: float | None = None,
                 variability: str | None = None, getter: Callable[[], float],
                 setter: Callable[[float], None] | None = None) -> None:
        check_unit(unit)
        variability = variability or ("fixed" if causality == "parameter" else "continuous")
        self._add(Real, name, causality, description, variability, start, getter, setter,
                  VariableInfo(unit, min, max, start))

    def add_integer(self, name: str, causality: str, description: str, *, start: int | None = None,
                    min: int | None = None, max: int | None = None, variability: str | None = None,
                    getter: Callable[[], int], setter: Callable[[int], None] | None = None) -> None:
        variability = variability or ("fixed" if causality == "parameter" else "discrete")
        self._add(Integer, name, causality, description, variability, start, getter, setter,
                  VariableInfo(None, min, max, start))

    def add_boolean(self, name: str, causality: str, description: str, *, start: bool | None = None,
                    variability: str | None = None, getter: Callable[[], bool],
                    setter: Callable[[bool], None] | None = None) -> None:
        variability = variability or ("fixed" if causality == "parameter" else "discrete")
        self._add(Boolean, name, causality, description, variability, start, getter, setter,
                  VariableInfo(start=start))

    def add_string(self, name: str, causality: str, description: str, *, start: str | None = None,
                   choices: tuple[str, ...] | None = None, variability: str | None = None,
                   getter: Callable[[], str], setter: Callable[[str], None] | None = None) -> None:
        variability = variability or ("fixed" if causality == "parameter" else "discrete")
        self._add(String, name, causality, description, variability, start, getter, setter,
                  VariableInfo(start=start, choices=choices))

    def add_parameters(self, fields, attribute: str) -> None:
        """One FMI parameter per dataclass field, its value in the dict `self.<attribute>`.

        The field's metadata gives the description and, where present, "unit", "min", "max"
        and "choices"; the start value's type picks String, Boolean, Integer or Real."""
        for f in fields:
            meta, name = f.metadata, f.name
            start = getattr(self, attribute)[name]

            def getter(name=name):
                return getattr(self, attribute)[name]

            def setter(value, name=name):
                getattr(self, attribute)[name] = value

            common = dict(start=start, getter=getter, setter=setter)
            if isinstance(start, str):
                self.add_string(name, "parameter", meta["description"], choices=meta.get("choices"), **common)
            elif isinstance(start, bool):
                self.add_boolean(name, "parameter", meta["description"], **common)
            elif isinstance(start, int):
                self.add_integer(name, "parameter", meta["description"], min=meta.get("min"),
                                 max=meta.get("max"), **common)
            else:
                self.add_real(name, "parameter", meta["description"], unit=meta.get("unit"),
                              min=meta.get("min"), max=meta.get("max"), **common)

    def _add(self, kind, name, causality, description, variability, start, getter, setter, info):
        if causality in ("input", "parameter"):
            if start is None or setter is None:
                raise ValueError(f"{name}: inputs and parameters need a start value and a setter")
        raw_getter = getter
        if causality == "output":
            getter = self._configured_getter(getter)
        variable = kind(name, causality=_CAUSALITY[causality], description=description,
                        variability=_VARIABILITY[variability], getter=getter, setter=setter)
        if causality in ("input", "parameter"):
            variable.start = start
        self.register_variable(variable, nested=False)
        vr = variable.value_reference
        self._raw_getters[vr] = raw_getter
        self._get_plans.clear()
        self._set_plans.clear()
        self.info[vr] = info
        self._causality[vr] = causality
        if causality == "parameter" and variability == "fixed":
            self._fixed.add(vr)

    def _configured_getter(self, getter):
        def configured():
            if not self._configured:
                self._configure_now()
            return getter()

        return configured

    def _who(self) -> str:
        return f"{self.model_identifier} '{self.instance_name}'"

    def bundled_package_dir(self, name: str) -> Path | None:
        """fmus/<name> as bundled in this instance's own resources; None outside an FMU.

        Load data files (MJCF, tables) from here, not via `__file__`: pythonfmu imports an
        FMU's code once per process, from the first instance's folder, which its importer
        may delete while later instances still run (FMPy's simulate_fmu does).
        """
        if not self.resources:
            return None
        package = type(self).__module__.split(".")[0]
        path = Path(self.resources) / package / name
        return path if path.is_dir() else None

    def _check(self, vr: int, value: Any, kind) -> None:
        var = self.vars.get(vr)
        if var is None:
            raise InputError(f"{self._who()}: no variable has valueReference {vr}")
        if not isinstance(var, kind):
            raise InputError(f"{self._who()}: {var.name} is not of type {kind.__name__}")
        causality = self._causality[vr]
        if causality not in ("input", "parameter"):
            raise InputError(f"{self._who()}: {var.name} is an {causality} and cannot be set")
        if vr in self._fixed and self._initialized:
            raise InputError(f"{self._who()}: parameter {var.name} is fixed after initialisation")
        info = self.info[vr]
        if kind is Real and not math.isfinite(value):
            raise InputError(f"{self._who()}: {causality} {var.name} = {value} is not a finite number")
        if (info.min is not None and value < info.min) or (info.max is not None and value > info.max):
            unit = f" {info.unit}" if info.unit else ""
            raise InputError(f"{self._who()}: {causality} {var.name} = {value!r} is outside "
                             f"[{info.min}, {info.max}]{unit}")
        if info.choices is not None and value not in info.choices:
            raise InputError(f"{self._who()}: {causality} {var.name} = {value!r} is not one of {list(info.choices)}")

    def _set(self, vrs, values, kind) -> None:
        plan = self._set_plan(vrs, kind)
        if plan is not None and not (plan.fixed and self._initialized) and self._accepts(plan, values):
            if plan.parameters:
                self._configured = False
            for setter, value in zip(plan.setters, values):
                setter(value)
            return
        self._set_checked(vrs, values, kind)

    def _set_plan(self, vrs, kind) -> Optional[_SetPlan]:
        """The plan of this list of value references, or None if the slow path must decide."""
        key = (kind, tuple(vrs))
        plan = self._set_plans.get(key)
        if plan is None:
            setters, low, high, choices = [], [], [], []
            parameters = fixed = False
            for vr in key[1]:
                var = self.vars.get(vr)
                causality = self._causality.get(vr)
                if var is None or not isinstance(var, kind) or causality not in ("input", "parameter"):
                    return None
                info = self.info[vr]
                setters.append(var.setter)
                bounds = _bounds(kind, info)
                low.append(bounds[0])
                high.append(bounds[1])
                choices.append(info.choices)
                parameters = parameters or causality == "parameter"
                fixed = fixed or vr in self._fixed
            ranged = kind is Real or kind is Integer
            plan = _SetPlan(tuple(setters), tuple(low) if ranged else None, tuple(high) if ranged else None,
                            tuple(choices) if any(c is not None for c in choices) else None, parameters, fixed)
            if len(self._set_plans) >= _PLAN_LIMIT:
                self._set_plans.clear()
            self._set_plans[key] = plan
        return plan

    @staticmethod
    def _accepts(plan: _SetPlan, values) -> bool:
        """True if every value passes `_check` (False: let `_check` find the first that does not)."""
        try:
            if plan.low is not None:
                for value, low, high in zip(values, plan.low, plan.high):
                    if not low <= value <= high:
                        return False
            if plan.choices is not None:
                for value, allowed in zip(values, plan.choices):
                    if allowed is not None and value not in allowed:
                        return False
        except TypeError:            # not comparable: `_check` names the variable and the value
            return False
        return True

    def _set_checked(self, vrs, values, kind) -> None:
        for vr, value in zip(vrs, values):       # check all first: a refused call changes nothing
            self._check(vr, value, kind)
        for vr, value in zip(vrs, values):
            if self._causality[vr] == "parameter":
                self._configured = False
            self.vars[vr].setter(value)

    # --- errors ---------------------------------------------------------------------------------
    def _guard(self, entry: str, call: Callable[[], Any], fallback: Any = None) -> Any:
        """Run an FMI entry point; turn any exception into an fmi2Error report."""
        try:
            return call()
        except Exception as error:  # noqa: BLE001 - nothing may reach pythonfmu (see module doc)
            if not self._errors_by_log:
                raise
            if isinstance(error, FmuError):
                message = str(error)
            else:
                message = (f"{self._who()}: internal error in {entry}: {type(error).__name__}: {error}\n"
                           + "".join(traceback.format_exception(error)))
            self.log(ERROR_MARKER + message, Fmi2Status.error)
            return fallback

    # --- FMI entry points -------------------------------------------------------------------------
    def set_real(self, vrs, values):
        self._guard("fmi2SetReal", lambda: self._set(vrs, values, Real))

    def set_integer(self, vrs, values):
        self._guard("fmi2SetInteger", lambda: self._set(vrs, values, Integer))

    def set_boolean(self, vrs, values):
        self._guard("fmi2SetBoolean", lambda: self._set(vrs, values, Boolean))

    def set_string(self, vrs, values):
        self._guard("fmi2SetString", lambda: self._set(vrs, values, String))

    def get_real(self, vrs):
        return self._guard("fmi2GetReal", lambda: self._get(vrs, Real, Fmi2Slave.get_real), [0.0] * len(vrs))

    def get_integer(self, vrs):
        return self._guard("fmi2GetInteger", lambda: self._get(vrs, Integer, Fmi2Slave.get_integer),
                           [0] * len(vrs))

    def get_boolean(self, vrs):
        return self._guard("fmi2GetBoolean", lambda: self._get(vrs, Boolean, Fmi2Slave.get_boolean),
                           [False] * len(vrs))

    def get_string(self, vrs):
        return self._guard("fmi2GetString", lambda: self._get(vrs, String, Fmi2Slave.get_string), [""] * len(vrs))

    def _get(self, vrs, kind, slow):
        """pythonfmu's Fmi2Slave.get_<type> (`slow`), from the getters looked up once per list of value
        references. Before the core is built, and for a list with an unknown reference or a variable of
        another type, `slow` runs: it builds the core, or raises what it always raised."""
        if self._configured:
            getters = self._get_plan(vrs, kind)
            if getters is not None:
                convert = _CONVERT[kind]
                return [convert(getter()) for getter in getters]
        return slow(self, vrs)

    def _get_plan(self, vrs, kind) -> Optional[tuple]:
        key = (kind, tuple(vrs))
        getters = self._get_plans.get(key)
        if getters is None:
            found = []
            for vr in key[1]:
                var = self.vars.get(vr)
                if var is None or not isinstance(var, kind):
                    return None
                found.append(self._raw_getters.get(vr, var.getter))
            getters = tuple(found)
            if len(self._get_plans) >= _PLAN_LIMIT:
                self._get_plans.clear()
            self._get_plans[key] = getters
        return getters

    def setup_experiment(self, start_time, stop_time=None, tolerance=None):
        self._guard("fmi2SetupExperiment", lambda: self.on_setup_experiment(start_time))

    def exit_initialization_mode(self):
        self._guard("fmi2ExitInitializationMode", self._exit_initialization)

    def do_step(self, current_time, step_size):
        # True even on error: the shim reports fmi2Error; False would make pythonfmu
        # answer fmi2Discard and mark the instance as terminated.
        self._guard("fmi2DoStep", lambda: self._do_step(current_time, step_size))
        return True

    def terminate(self):
        self._guard("fmi2Terminate", self.on_terminate)

    def _get_fmu_state(self):
        return self._guard("fmi2GetFMUstate", self.snapshot)

    def _set_fmu_state(self, state):
        self._guard("fmi2SetFMUstate", lambda: self.restore(state))

    # --- life cycle (what wrappers implement) -----------------------------------------------------
    def configure(self) -> None:
        """Build or rebuild `self.core` from the current parameters (`build_core`, which validates
        them); a wrapper that derives more from its core extends this."""
        self.core = self.build_core()

    def step(self, current_time: float, step_size: float) -> None:
        """Advance the core by one communication step (wrappers implement this)."""
        raise NotImplementedError

    def on_setup_experiment(self, start_time: float) -> None:
        if start_time != 0.0:
            self.log_info(f"{self._who()}: start time {start_time} s")

    def on_terminate(self) -> None:
        pass

    def _configure_now(self) -> None:
        self.configure()
        self._configured = True

    def _exit_initialization(self) -> None:
        if not self._configured:
            self._configure_now()
        self._initialized = True

    def _do_step(self, current_time: float, step_size: float) -> None:
        self.check_step(current_time, step_size)
        self.step(current_time, step_size)

    def check_step(self, current_time: float, step_size: float) -> None:
        """Refuse a communication step this FMU's discretisation cannot take."""
        if not self._configured:
            self._configure_now()
        if not (step_size > 0 and math.isfinite(step_size)):
            raise StepError(f"{self._who()}: communication step {step_size!r} s at t = {current_time} s "
                            "must be a positive number")
        if not self.variable_step and abs(step_size - self.step_size) > 1e-9 * self.step_size:
            raise StepError(f"{self._who()}: takes communication steps of {self.step_size} s only, got "
                            f"{step_size!r} s at t = {current_time} s")

    # --- logging through the FMI logger -------------------------------------------------------
    def log_info(self, message: str) -> None:
        self.log(message, Fmi2Status.ok)

    def log_warning(self, message: str) -> None:
        self.log(message, Fmi2Status.warning)
