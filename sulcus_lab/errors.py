"""Exceptions of the pipeline."""

from __future__ import annotations


class PipelineInputError(ValueError):
    """Bad input to a pipeline command (a missing file, an inconsistent option).

    The message names the file or option, the value and what was expected. The CLI
    prints it and exits with status 2.
    """
