"""Errors an FMU reports as fmi2Error (recoverable by the master), not fmi2Fatal.

pythonfmu turns every Python exception into fmi2Fatal and logs `repr(exception)`. The
project's status shim (fmus/fmu_build/status_shim.c) recognises the marker that
`FmuError.__repr__` writes and returns fmi2Error instead, with the message alone.
Any other exception stays fmi2Fatal: it means a bug, not bad input.
"""

ERROR_MARKER = "fmi2Error: "


class FmuError(Exception):
    """Base of the errors that become fmi2Error; the message names the thing and the value."""

    def __repr__(self) -> str:  # read by pythonfmu's exception handler, then by the shim
        return ERROR_MARKER + str(self)


class InputError(FmuError):
    """An input or parameter value the component cannot take (NaN, out of range)."""


class ParameterError(FmuError):
    """A parameter set that is refused at initialisation (negative gain, inverted bounds)."""


class StepError(FmuError):
    """A step the component cannot take (unsupported step size, unstable physics, a
    communication point other than the FMU's time, a non-finite output)."""


class CallOrderError(FmuError):
    """A call the FMI 2.0 co-simulation state machine does not allow in the instance's
    current state (fmi2DoStep before initialisation, fmi2ExitInitializationMode twice, ...)."""
