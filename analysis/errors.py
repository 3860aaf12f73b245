"""The one exception type for bad experiment input."""

from __future__ import annotations


class ExperimentError(ValueError):
    """Bad input in an experiment folder.

    The message names the file, the key or line, the value found and what was expected,
    so that a user can fix the folder without reading a traceback. The CLI prints it and
    exits with status 2.
    """
