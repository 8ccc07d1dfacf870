"""The FMI logger callback: shows every FMU message and keeps them for error reports."""

from __future__ import annotations

import sys
from dataclasses import dataclass
from typing import Callable

from fmpy import calloc, free
from fmpy.fmi2 import (fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE, fmi2CallbackFunctions,
                       fmi2CallbackLoggerTYPE)

STATUS_NAMES = ("ok", "warning", "discard", "error", "fatal", "pending")
FMI2_WARNING, FMI2_ERROR = 1, 3


@dataclass(frozen=True)
class LogMessage:
    instance: str
    status: int
    category: str
    text: str

    def __str__(self) -> str:
        status = STATUS_NAMES[self.status] if 0 <= self.status < len(STATUS_NAMES) else str(self.status)
        return f"[{self.instance}] {status}: {self.text}"


def _to_stderr(line: str) -> None:
    print(line, file=sys.stderr)


def _unformat(text: str) -> str:
    """A printf format without arguments as printf prints it: '%%' is '%'."""
    return text.replace("%%", "%") if "%" in text else text


class FmuLog:
    """One logger for every instance of a run (the instance name tells them apart)."""

    def __init__(self, show: Callable[[str], None] | None = _to_stderr, min_status: int = 0) -> None:
        self.show = show
        self.min_status = min_status        # show messages of this status and worse
        self.messages: list[LogMessage] = []
        self._callbacks = fmi2CallbackFunctions()
        self._callbacks.logger = fmi2CallbackLoggerTYPE(self._receive)
        self._callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
        self._callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
        # No FMPy logger proxy (fmpy.logging.addLoggerProxy): it keeps the Python callback in one
        # process-wide C pointer, so the newest FmuLog received every instance's messages and, once
        # that FmuLog was freed, the next message from an older instance called freed memory (a
        # segfault). Each instance here calls its own log's callback; the message is the format
        # string itself, which FMUs without printf arguments (ours: the status shim doubles '%')
        # give as the text.

    @property
    def callbacks(self) -> fmi2CallbackFunctions:
        return self._callbacks

    def _receive(self, _env, instance: bytes, status: int, category: bytes, text: bytes) -> None:
        message = LogMessage(instance.decode(errors="replace") if instance else "", status,
                             category.decode(errors="replace") if category else "",
                             _unformat(text.decode(errors="replace")) if text else "")
        self.messages.append(message)
        if self.show is not None and status >= self.min_status:
            self.show(str(message))

    def problem_of(self, instance: str, since: int = 0) -> str | None:
        """The text of the instance's last error (else warning) message logged at or after index `since`."""
        for least in (FMI2_ERROR, FMI2_WARNING):
            for message in reversed(self.messages[since:]):
                if message.instance == instance and message.status >= least:
                    return message.text
        return None
