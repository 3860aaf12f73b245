"""Scenes, each the least model its claim needs (biot, halfspace, strip).

Each exposes ``solve(**params, progress=None)`` returning a result with ``summary()``
and ``arrays()``.
"""
