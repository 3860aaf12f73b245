"""Scenes: each the least model its claim needs (biot, halfspace, strip); each exposes
``solve(**params, progress=None)`` returning a result with ``summary()`` and ``arrays()``."""
