"""Simulation against experiment: :mod:`.mapping` (simulation units to the lab's),
:mod:`.caustics` (caustic events and rasters compared), :mod:`.force_model` and
:mod:`.forcefit` (the model force curve and its fit to the measured one),
:mod:`.comparison` (``compare_folder``: all of it for one folder)."""
