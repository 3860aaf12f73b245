"""2D ray optics: scenes of refracting polygons, rays, vector Snell refraction, screens
and irradiance rasters (lengths in whatever unit the caller uses, typically mm).

Modules: ``geometry`` (polygons, validation, smoothed normals), ``horseshoe`` (full
section from the solver's half outline, bonded fold or air slit, surface labels),
``scene`` (bodies, slits, opaque parts, screen; compilation), ``linespace`` (the
line-space table of a scene's segments), ``intersect`` (nearest hits), ``fresnel``,
``trace`` (non-sequential tracer), ``source`` (laser profile, ray fans), ``screen``
(pair deposition, histograms, blur), ``ledger`` (flux budget),
``render`` (``render_raster``, ``render_history``: the pipeline's entry points),
``shapes`` (parametric horseshoes for tests and demos).

This package imports only numpy and scipy; it never imports ``solver``, ``analysis``
or ``sulcus_lab``.
"""
