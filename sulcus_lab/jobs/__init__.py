"""Running many jobs: :mod:`.executor` (local processes or Dask) and
:mod:`.strip_sweep` (a strip diagram over many B, resumable)."""
