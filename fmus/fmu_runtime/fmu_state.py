"""The FMU state of a `ContractSlave`: plain data that names its FMU, restored transactionally.

A state (`FmuState.state_data`) is a dict of plain data (fmu_runtime/state_codec.py):

    header      {"format": 1, "model_identifier": ..., "guid": ..., "build": <build digest>}
    parameters  {FMI name: value} of every parameter
    inputs      {FMI name: value} of every input
    core        core.get_state() (None before the core is built)
    flags       {"configured": bool, "initialized": bool, "phase", "start_time", "stop_time",
                "time_ticks"}: the wrapper's own life cycle, its FMI 2.0 phase and time (slave.py)
    wrapper     what a wrapper adds (`wrapper_state`), e.g. the plant's video frame count

`restore` checks all of it before it changes anything: the header (this FMU, this build,
this format), every parameter and input (type, range, choices, as fmi2Set<Type> would),
the flags and the core's state, which is set on a core built aside from the state's
parameters when they differ from the current ones (the core's `set_state` checks every
field before it assigns any). A refused state raises InputError (fmi2Error) and leaves the
instance as it was. A core's state holds no derived objects (Pinocchio models, paths):
restoring is a core built from the parameters plus `set_state`.

Serialised (`_fmu_state_to_bytes`, on the class: pythonfmu has no instance there) the state
is `state_codec.encode`'s bytes. `_fmu_state_from_bytes` never raises (pythonfmu would
answer fmi2Fatal and release the instance): bytes that are not a state of this FMU give a
`RejectedState`, which `restore` refuses with fmi2Error, and which serialises to
REJECTED_MAGIC + the reason, so that the status shim can report it at fmi2DeSerializeFMUstate.
"""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path
from typing import Any, Optional

from pythonfmu import Boolean, Integer, Real, String

from . import state_codec
from .errors import FmuError, InputError
from .state_fields import StateReader

FORMAT = state_codec.FORMAT_VERSION
REJECTED_MAGIC = b"NKREJCT\x00"     # status_shim.c: STATE_REJECTED_MAGIC
STATE_KEYS = ("header", "parameters", "inputs", "core", "flags", "wrapper")
HEADER_KEYS = ("format", "model_identifier", "guid", "build")
FLAG_KEYS = ("configured", "initialized", "phase", "start_time", "stop_time", "time_ticks")
_KIND_OF = ((Real, "Real"), (Integer, "Integer"), (Boolean, "Boolean"), (String, "String"))
_CONVERT = {"Real": float, "Integer": int, "Boolean": bool, "String": str}


class FmuState:
    """One saved state of an FMU instance: plain data, never changed once made."""

    __slots__ = ("state_data", "_encoded")

    def __init__(self, data: dict, encoded: Optional[bytes] = None) -> None:
        self.state_data = data
        self._encoded = encoded

    def encoded(self) -> bytes:
        """The serialised bytes (made once: pythonfmu asks for the size, then for the bytes)."""
        if self._encoded is None:
            header = self.state_data["header"]
            self._encoded = state_codec.encode(self.state_data, guid=header["guid"],
                                               model_identifier=header["model_identifier"])
        return self._encoded


class RejectedState:
    """What fmi2DeSerializeFMUstate made of bytes that are not a state of this FMU."""

    __slots__ = ("rejected_reason",)

    def __init__(self, reason: str) -> None:
        self.rejected_reason = reason


def build_identity(model_identifier: str, resources: Optional[str]) -> dict[str, Any]:
    """The state header of this FMU: its GUID and build digest from resources/build_info.json
    (empty outside a built FMU)."""
    guid = build = ""
    if resources:
        try:
            info = json.loads((Path(resources) / "build_info.json").read_text())
            guid, build = str(info.get("guid", "")), str(info.get("digest", ""))
        except (OSError, ValueError):
            pass
    return {"format": FORMAT, "model_identifier": model_identifier, "guid": guid, "build": build}


class _Variable:
    """A parameter or input as a state holds it: its accessors and what a value must satisfy."""

    __slots__ = ("name", "kind", "getter", "setter", "type", "low", "high", "choices", "rule")

    def __init__(self, var, kind: str, info) -> None:
        self.name, self.kind, self.getter, self.setter = var.name, kind, var.getter, var.setter
        self.type = _CONVERT[kind]            # the Python type of the kind, also its conversion
        self.low = self.high = self.choices = None
        if kind in ("Real", "Integer"):       # as ContractSlave._check: Reals finite, within [min, max]
            largest = sys.float_info.max if kind == "Real" else math.inf
            self.low = -largest if info.min is None else max(info.min, -largest)
            self.high = largest if info.max is None else min(info.max, largest)
            self.rule = f"{'a finite Real' if kind == 'Real' else 'an Integer'} in [{info.min}, {info.max}]"
        elif kind == "String" and info.choices is not None:
            self.choices = tuple(info.choices)
            self.rule = f"a String, one of {list(info.choices)}"
        else:
            self.rule = f"a {kind}"


class FmuStateSupport:
    """get/set/serialise FMU state for ContractSlave (mixed in; uses its vars, info, core)."""

    # --- what a wrapper implements ---------------------------------------------------------------
    def build_core(self) -> Any:
        """A new core from the current parameter values (ParameterError if they are refused);
        `configure()` installs it, `restore` builds one aside."""
        raise NotImplementedError(f"{type(self).__name__} must implement build_core()")

    def wrapper_state(self) -> dict:
        """The wrapper's own plain data beyond parameters, inputs and core (default: none)."""
        return {}

    def check_wrapper_state(self, fields: Any) -> Any:
        """Check `wrapper_state()` data of a state (ValueError); the result goes to apply."""
        StateReader(fields, self.model_identifier, (), "state.wrapper")
        return None

    def apply_wrapper_state(self, checked: Any, new_core: bool) -> None:
        """Install what check_wrapper_state returned (must not fail); new_core: the core was replaced."""

    def after_restore(self) -> None:
        """Refresh what the wrapper derives from the core (e.g. cached outputs)."""

    def state_inputs(self) -> dict[str, Any]:
        """{name: value} of every input, through the variables' getters (a wrapper that keeps
        its inputs in one array may override this and `set_state_inputs`, for speed)."""
        return {v.name: v.type(v.getter()) for v in self._state_variables()[1]}

    def set_state_inputs(self, values: dict[str, Any]) -> None:
        """Set every input from checked {name: value}, through the variables' setters."""
        for v in self._state_variables()[1]:
            v.setter(values[v.name])

    # --- snapshot --------------------------------------------------------------------------------
    def snapshot(self) -> FmuState:
        parameters = self._state_variables()[0]
        configured = bool(self._configured and self.core is not None)
        return FmuState({
            "header": dict(self._identity),
            "parameters": {v.name: v.type(v.getter()) for v in parameters},
            "inputs": self.state_inputs(),
            "core": self.core.get_state() if configured else None,
            "flags": {"configured": configured, "initialized": bool(self._initialized), **self._life_cycle_state()},
            "wrapper": self.wrapper_state(),
        })

    # --- restore ---------------------------------------------------------------------------------
    def restore(self, state: Any) -> None:
        try:
            plan = self._restore_plan(state)
        except ValueError as error:
            raise InputError(f"{self._who()}: fmi2SetFMUstate refused, the instance is unchanged: {error}") from None
        self._apply_restore(*plan)

    def _restore_plan(self, state: Any) -> tuple:
        """Everything restore will install, checked; raises ValueError and changes nothing."""
        own = self.model_identifier
        reason = getattr(state, "rejected_reason", None)       # any FMU's runtime copy of the class
        if isinstance(reason, str):
            raise ValueError(reason)
        data = getattr(state, "state_data", None)
        if not isinstance(data, dict):
            raise ValueError(f"a {type(state).__name__} is not an FMU state of {own}")
        fields = StateReader(data, own, STATE_KEYS)
        self._check_header(fields.section("header", HEADER_KEYS))

        parameter_vars, input_vars = self._state_variables()
        parameters = self._checked_values(fields, "parameters", parameter_vars)
        inputs = self._checked_values(fields, "inputs", input_vars)
        flags = fields.section("flags", FLAG_KEYS)
        configured, initialized = flags.boolean("configured"), flags.boolean("initialized")
        life_cycle = self._check_life_cycle(flags, configured)
        wrapper = self.check_wrapper_state(data["wrapper"])

        if not configured:
            if data["core"] is not None:
                raise ValueError("state.core must be None in a state taken before the core was built")
            return parameters, inputs, None, False, initialized, wrapper, True, life_cycle
        reuse = self._configured and self.core is not None and \
            [v.getter() for v in parameter_vars] == list(parameters.values())
        core = self.core if reuse else self._core_aside(parameter_vars, parameters)
        core.set_state(data["core"])          # checks every field first; the last step that may fail
        return parameters, inputs, core, True, initialized, wrapper, not reuse, life_cycle

    def _check_header(self, header: StateReader) -> None:
        own = self._identity
        model, guid = header.text("model_identifier"), header.text("guid")
        version, build = header.integer("format"), header.text("build")
        if model != own["model_identifier"]:
            raise ValueError(f"state of {model} (guid {guid or '-'}) given to {own['model_identifier']}")
        if version != own["format"] or guid != own["guid"] or build != own["build"]:
            raise ValueError(f"state format {version} from build {build or '-'} (guid {guid or '-'}), this is "
                             f"format {own['format']}, build {own['build'] or '-'} (guid {own['guid'] or '-'})")

    def _checked_values(self, fields: StateReader, key: str, variables: list[_Variable]) -> dict[str, Any]:
        """{name: value} of a state's parameters or inputs, each as fmi2Set<Type> would accept it
        (type, finite, [min, max], choices; a fixed parameter is restored like any other)."""
        section = fields.section(key, [v.name for v in variables])
        given, values = section.state, {}
        for v in variables:
            value = given[v.name]
            kind = type(value)
            if v.kind == "Real" and kind is int:
                value, kind = float(value), float
            if kind is not v.type or (v.low is not None and not v.low <= value <= v.high) \
                    or (v.choices is not None and value not in v.choices):
                raise section.error(f"state.{key}.{v.name} = {value!r:.80} is refused: fmi2Set{v.kind} takes {v.rule}")
            values[v.name] = value
        return values

    def _core_aside(self, variables: list[_Variable], parameters: dict[str, Any]) -> Any:
        """A core built from the state's parameters; the instance's own values are put back."""
        current = [v.getter() for v in variables]
        for v in variables:
            v.setter(parameters[v.name])
        try:
            return self.build_core()
        except FmuError as error:
            raise ValueError(f"its parameters build no core: {error}") from None
        finally:
            for v, value in zip(variables, current):
                v.setter(value)

    def _apply_restore(self, parameters, inputs, core, configured, initialized, wrapper, new_core,
                       life_cycle) -> None:
        """Install a checked plan: only assignments, nothing here may fail."""
        for v in self._state_variables()[0]:
            v.setter(parameters[v.name])
        self.set_state_inputs(inputs)
        self.core = core
        self._configured = configured
        self._initialized = initialized
        self._restore_life_cycle(life_cycle)
        self.apply_wrapper_state(wrapper, new_core)
        if configured:
            self.after_restore()

    def _state_variables(self) -> tuple[list[_Variable], list[_Variable]]:
        """(parameters, inputs) in value-reference order, looked up once."""
        found = getattr(self, "_state_variable_lists", None)
        if found is None or found[0] != len(self.vars):
            lists: dict[str, list[_Variable]] = {"parameter": [], "input": []}
            for vr in sorted(self.vars):
                causality = self._causality.get(vr)
                if causality in lists:
                    var = self.vars[vr]
                    kind = next(name for cls, name in _KIND_OF if isinstance(var, cls))
                    lists[causality].append(_Variable(var, kind, self.info[vr]))
            found = (len(self.vars), lists["parameter"], lists["input"])
            self._state_variable_lists = found
        return found[1], found[2]

    # --- bytes (called on the class by pythonfmu) ---------------------------------------------
    @classmethod
    def _fmu_state_to_bytes(cls, state: Any) -> bytes:
        try:
            reason = getattr(state, "rejected_reason", None)
            if isinstance(reason, str):
                return REJECTED_MAGIC + reason.encode("utf-8", "replace")
            return state.encoded()
        except Exception as error:  # noqa: BLE001 - an exception here is fmi2Fatal in pythonfmu
            return REJECTED_MAGIC + f"{cls.model_identifier}: this FMU state cannot be serialised: {error}".encode(
                "utf-8", "replace")

    @classmethod
    def _fmu_state_from_bytes(cls, data: bytes) -> Any:
        try:
            guid, model, tree = state_codec.decode(data)
            if model != cls.model_identifier:
                return RejectedState(f"state of {model} (guid {guid}) given to {cls.model_identifier}")
            header = tree.get("header") if isinstance(tree, dict) else None
            if not (isinstance(header, dict) and header.get("guid") == guid
                    and header.get("model_identifier") == model):
                return RejectedState("the state's header does not match its binary header")
            return FmuState(tree, bytes(data))
        except Exception as error:  # noqa: BLE001 - an exception here is fmi2Fatal in pythonfmu
            return RejectedState(f"not a serialised state of {cls.model_identifier}: {error}")
