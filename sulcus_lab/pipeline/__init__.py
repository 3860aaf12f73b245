"""An experiment folder into ``processed/`` and the runs behind the CLI:
:mod:`.process` (the orchestrator), :mod:`.stage` (the stage framework),
:mod:`.stages` (force, caustic, high-speed and beads stages), :mod:`.solve`,
:mod:`.dynamics` (the gradient flows of ``solve dynamics``), :mod:`.trace` (shapes
into caustic rasters), :mod:`.demo` and :mod:`.report` (the bundled sample end to
end). Reading a processed folder back is :mod:`sulcus_lab.measured`."""
