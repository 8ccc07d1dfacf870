"""Drive one FMU through FMPy's FMU2Slave and keep what its logger said (test helper)."""

from __future__ import annotations

import ctypes
from dataclasses import dataclass, field
from pathlib import Path

from fmpy import extract, read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import (FMU2Slave, fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE,
                       fmi2CallbackFunctions, fmi2CallbackLoggerTYPE)

FMI2_OK, FMI2_WARNING, FMI2_DISCARD, FMI2_ERROR, FMI2_FATAL = range(5)


@dataclass
class Message:
    instance: str
    status: int
    category: str
    text: str


@dataclass
class LoadedFmu:
    """An extracted FMU: its model description and a value-reference table."""

    path: Path
    directory: str
    description: object
    vr: dict[str, int] = field(default_factory=dict)

    @classmethod
    def load(cls, path: Path, directory: Path | None = None) -> "LoadedFmu":
        md = read_model_description(str(path))
        unzipped = extract(str(path), unzipdir=str(directory) if directory else None)
        return cls(path, unzipped, md, {v.name: v.valueReference for v in md.modelVariables})


class Instance:
    """One FMU instance with a message-collecting logger."""

    def __init__(self, fmu: LoadedFmu, name: str = "instance", logging_on: bool = False) -> None:
        self.fmu = fmu
        self.name = name
        self.messages: list[Message] = []

        def log(env, instance, status, category, text):
            self.messages.append(Message(instance.decode() if instance else "", status,
                                         category.decode() if category else "", text.decode()))

        callbacks = fmi2CallbackFunctions()
        callbacks.logger = fmi2CallbackLoggerTYPE(log)
        callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(_calloc)
        callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(_free)
        self._callbacks = callbacks          # keep the ctypes callbacks alive
        self.slave = FMU2Slave(guid=fmu.description.guid, unzipDirectory=fmu.directory,
                               modelIdentifier=fmu.description.coSimulation.modelIdentifier, instanceName=name)
        self.slave.instantiate(loggingOn=logging_on, callbacks=callbacks)

    def initialize(self, start: float = 0.0, **values) -> "Instance":
        self.slave.setupExperiment(startTime=start)
        self.slave.enterInitializationMode()
        self.set(**values)
        self.slave.exitInitializationMode()
        return self

    def initialize_status(self, start: float = 0.0, **values) -> int:
        """Initialise with these values; the status of the first call that fails, else FMI2_OK."""
        self.slave.setupExperiment(startTime=start)
        self.slave.enterInitializationMode()
        status = self.status_of(lambda: self.set(**values))
        return status if status != FMI2_OK else self.status_of(self.slave.exitInitializationMode)

    def set(self, **values) -> None:
        for name, value in values.items():
            self.set_value(name, value)

    def set_value(self, name: str, value) -> None:
        vr = [self.fmu.vr[name]]
        kind = self.type_of(name)
        {"Real": self.slave.setReal, "Integer": self.slave.setInteger, "Boolean": self.slave.setBoolean,
         "String": self.slave.setString}[kind](vr, [value])

    def get(self, *names: str) -> list:
        out = []
        for name in names:
            kind = self.type_of(name)
            getter = {"Real": self.slave.getReal, "Integer": self.slave.getInteger,
                      "Boolean": self.slave.getBoolean, "String": self.slave.getString}[kind]
            out.append(getter([self.fmu.vr[name]])[0])
        return out

    def type_of(self, name: str) -> str:
        return next(v.type for v in self.fmu.description.modelVariables if v.name == name)

    def status_of(self, call) -> int:
        """The FMI status of a call (FMI2_OK when it raised nothing)."""
        try:
            call()
        except FMICallException as error:
            return error.status
        return FMI2_OK

    def last(self) -> Message:
        return self.messages[-1]


_libc = ctypes.CDLL(None)
_libc.calloc.restype = ctypes.c_void_p
_libc.calloc.argtypes = [ctypes.c_size_t, ctypes.c_size_t]
_libc.free.argtypes = [ctypes.c_void_p]


def _calloc(n, size):
    return _libc.calloc(n, size)


def _free(pointer):
    _libc.free(pointer)
