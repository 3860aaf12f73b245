"""2D ray optics: scenes of refracting polygons, rays, vector Snell refraction, screens
and irradiance rasters (lengths in whatever unit the caller uses, typically mm).

This package imports only numpy and scipy; it never imports ``solver``, ``analysis``
or ``sulcus_lab``.
"""
