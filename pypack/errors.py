"""Exceptions raised by pypack; every message names the parameter and what is allowed."""

from __future__ import annotations


class PypackError(Exception):
    """Base class of all pypack errors."""


class ParameterError(PypackError, ValueError):
    """A scene or call parameter is missing, of the wrong type, or out of range."""


class UnstableStepError(PypackError):
    """The time step is too large for the contact stiffness (the paper's eq. 23)."""


class RSASaturationError(PypackError):
    """Random sequential addition could not reach the requested layer density."""


class RunInterrupted(PypackError):
    """A run was asked to stop (e.g. by Ctrl-C) and stopped cleanly before finishing."""


class UnsettledPackWarning(UserWarning):
    """The last settling stage ended with the bed still moving or not in contact."""
