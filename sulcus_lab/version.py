"""The package version (``sulcus_lab.__version__``), in a module of its own so that
the modules that record it (provenance, HDF5 attributes, output markers) need not
import the package's ``__init__``."""

from __future__ import annotations

__version__ = "0.1.0"
