"""Exceptions of the optics package."""

from __future__ import annotations


class OpticsInputError(ValueError):
    """Bad scene, source or screen (the message names the item, the value and what was
    expected). The CLI prints it and exits with status 2."""
