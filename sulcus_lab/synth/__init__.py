"""Synthetic experiment folders from a simulation: :mod:`.twin` (``make_twin``),
with the force log (:mod:`.force`), caustic (:mod:`.caustic`), video (:mod:`.video`)
and beads image (:mod:`.beads`) it writes."""
