"""Measurements: experiment folders, force logs, video of the refracted light,
high-speed records and bead images (units in names: ``_mm``, ``_s``, ``_N``).

This package imports numpy, scipy, pandas and OpenCV; it never imports ``solver``,
``optics`` or ``sulcus_lab``.
"""
