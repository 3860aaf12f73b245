"""An experiment folder's measurements, below both ``pipeline`` and ``compare``:
:mod:`.layout` (the names inside ``processed/``), :mod:`.results` (``open_results``:
a processed folder read back as pandas objects) and :mod:`.force` (the measured
force, read from ``processed/results.h5`` or analysed in memory, the one force-log
analysis that ``process`` runs too)."""
