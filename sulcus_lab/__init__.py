"""The lab's pipeline: experiment <-> simulation mapping, fits, figures and the CLI.

``sulcus_lab.open_results(DIR)`` reads a processed folder back as pandas objects
(:mod:`sulcus_lab.pipeline.results`).
"""

from __future__ import annotations

from typing import Any

__version__ = "0.1.0"
__all__ = ["__version__", "open_results"]


def __getattr__(name: str) -> Any:
    # imported on first use: pandas and h5py stay out of `sulcus-lab --help`
    if name == "open_results":
        from sulcus_lab.pipeline.results import open_results

        return open_results
    raise AttributeError(f"module 'sulcus_lab' has no attribute {name!r}")
