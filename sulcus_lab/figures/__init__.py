"""Figures (matplotlib only here): strip diagrams (:mod:`.strip`), ray-tracing
(:mod:`.optics`), force (:mod:`.force`), video (:mod:`.video`) and comparison
(:mod:`.compare`) figures."""
