"""The lab's pipeline: experiment <-> simulation mapping, fits, figures and the CLI.

``sulcus_lab.open_results(DIR)`` reads a processed folder back as pandas objects
(:mod:`sulcus_lab.measured.results`).
"""

from __future__ import annotations

from typing import Any

from sulcus_lab.version import __version__

__all__ = ["__version__", "open_results"]


def __getattr__(name: str) -> Any:
    # lazy (heavy): pandas and h5py stay out of `import sulcus_lab` and `--help`
    if name == "open_results":
        from sulcus_lab.measured.results import open_results

        return open_results
    raise AttributeError(f"module 'sulcus_lab' has no attribute {name!r}")
