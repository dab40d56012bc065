"""The project's error hierarchy.

Every error a user can cause (bad parameters, bad files, bad telemetry) is raised as a
subclass of :class:`NutationSimError`, so that command-line tools and nodes can report
it in one line instead of a traceback. Each subpackage adds its own subclasses.
"""

from __future__ import annotations


class NutationSimError(Exception):
    """Base class of every error this project raises on purpose."""


class ParameterError(NutationSimError, ValueError):
    """A physical or configuration parameter is missing, non-finite or out of range."""


class IntegrationError(NutationSimError, ArithmeticError):
    """The integrator could not produce a finite state."""


class EstimationError(NutationSimError):
    """The telemetry cannot be fitted (too short, malformed, nothing to fit)."""


class BagError(NutationSimError):
    """A bag cannot be read or written (missing, corrupt, truncated, unsupported)."""


class InputFileError(NutationSimError):
    """A user-supplied file (CSV, YAML) is missing or malformed."""
