"""Simulation against experiment: :mod:`.mapping` (simulation units to the lab's),
:mod:`.diagram` (a branches file as model curves), :mod:`.caustics` (caustic events
and rasters compared), :mod:`.force_model` and :mod:`.forcefit` (the model force curve
and its fit to the measured one), :mod:`.fit_folder` (``fit-force``),
:mod:`.comparison` (``compare_folder``: all of it for one folder), :mod:`.dynamics`
(the simulated growth against the high-speed record), :mod:`.planning` (``plan``).
The measured side is read through :mod:`sulcus_lab.measured`."""
