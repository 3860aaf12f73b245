"""Scenes, each the least model its claim needs: ``biot``, ``halfspace``, ``strip``
and ``beam`` (with ``halfspace_skin``, the skinned half-space, and ``bending``).

The scene contract: a scene module (or package) exposes ``solve(**params,
progress=None)`` returning a result with ``summary()`` (headline numbers, JSON-able)
and ``arrays()`` (nested dicts of (array, units) pairs). ``sulcus-lab solve`` finds
the scenes in its registry (:mod:`sulcus_lab.cli.scenes`). Scenes with contact
(strip, beam, skinned half-space) build their continuation problem on
:class:`solver.scenes.contact_scene.ContactScene`.
"""
