"""Exceptions of the solver package."""

from __future__ import annotations


class SolverInputError(ValueError):
    """Bad parameters given to the solver (the message names the parameter, the value
    and what was expected). The CLI prints it and exits with status 2."""
