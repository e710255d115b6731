"""Exceptions raised by pypack; every message names the parameter and what is allowed."""

from __future__ import annotations


class PypackError(Exception):
    """Base class of all pypack errors."""


class ParameterError(PypackError, ValueError):
    """A scene or call parameter is missing, of the wrong type, or out of range."""


class UnstableStepError(PypackError):
    """The time step is too large for the contact stiffness (the paper's eq. 23)."""


class ConfirmationRequired(PypackError):
    """A run is estimated to take long (above an hour); it starts only when confirmed
    (``yes=True``, ``--yes``)."""


class OutputError(PypackError):
    """An output file cannot be written: its folder cannot be made, it is one of the
    inputs, the disk is full or writing is not permitted. The message names the file
    and the cause."""


class RSASaturationError(PypackError):
    """Random sequential addition could not reach the requested layer density."""


class RunInterrupted(PypackError):
    """A run was asked to stop (Ctrl-C, SIGTERM or SIGHUP) and stopped cleanly before
    finishing; ``signum`` is the signal's number (SIGINT, 2, where none is known)."""

    def __init__(self, message: str = "", signum: int = 2) -> None:
        super().__init__(message)
        self.signum = int(signum)


class UnsettledPackWarning(UserWarning):
    """The last settling stage ended with the bed still moving or not in contact."""
